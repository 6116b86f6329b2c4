//! Generates the ROS message types from the definitions committed under `msg/` (no ROS
//! installation needed): `ros1_msgs.rs` always, `ros2_msgs.rs` with the `ros2` feature.

use std::path::{Path, PathBuf};

fn generate(root: &Path, version: &str, out: &Path) {
    let dir = root.join("msg").join(version);
    println!("cargo:rerun-if-changed={}", dir.display());
    let (tokens, files) =
        roslibrust_codegen::find_and_generate_ros_messages_without_ros_package_path(vec![
            dir.clone(),
        ])
        .unwrap_or_else(|e| panic!("generating ROS messages from {}: {e}", dir.display()));
    for f in files {
        println!("cargo:rerun-if-changed={}", f.display());
    }
    let path = out.join(format!("{version}_msgs.rs"));
    std::fs::write(&path, tokens.to_string())
        .unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
}

fn main() {
    let root = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("set by cargo"));
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("set by cargo"));
    println!("cargo:rerun-if-changed=build.rs");
    generate(&root, "ros1", &out);
    if std::env::var_os("CARGO_FEATURE_ROS2").is_some() {
        generate(&root, "ros2", &out);
    }
}
