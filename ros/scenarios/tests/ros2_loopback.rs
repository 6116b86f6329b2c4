//! ROS 2 (feature `ros2`) without a ROS 2 installation: nodes of roslibrust's rmw_zenoh
//! backend talking peer to peer over loopback TCP (no router, no multicast), first two nodes
//! in this process, then the controller and the simulated robot as separate processes. What
//! this does not show: interoperation with rclcpp/rclpy nodes (no ROS 2 here); the message
//! definitions are checked against ROS 2's type hashes in `src/transport/ros2.rs`.
#![cfg(feature = "ros2")]

use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use denmpc_ros::msg::ros2::{geometry_msgs, std_msgs};
use denmpc_ros::stamp::Stamp;
use denmpc_ros::transport::Backend;
use denmpc_ros::transport::ros2::{Ros2, ZenohOptions, connect};
use roslibrust::{Publish, Subscribe, TopicProvider};

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Waits until a child's Zenoh session listens on `port`, so that the next port is picked
/// only after the child has bound its own (`free_port` releases the port it found; two picks
/// before the children bind can collide). Added after one CI failure whose cause is not known
/// (the pose stayed at the start and the controller's status never came; the children's
/// output went to /dev/null then, now to `log_file`). Not the cause: a controller started
/// before the robot's listener (Zenoh retries the connection; tried with a 2 s delay).
fn wait_for_listener(port: u16, who: &str) {
    let start = Instant::now();
    while TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "{who}: nothing listens on port {port} after 30 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A file for a child's standard error, printed when the test fails.
fn log_file(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("ros2_loopback-{}-{name}.log", std::process::id()))
}

fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

#[test]
fn two_nodes_exchange_messages_over_zenoh_loopback() {
    let rt = runtime();
    let port = free_port();
    let a = connect(
        &rt,
        &ZenohOptions {
            listen: vec![endpoint(port)],
            connect: vec![],
            domain_id: 0,
        },
        "loopback_a",
    )
    .unwrap();
    let b = connect(
        &rt,
        &ZenohOptions {
            listen: vec![endpoint(free_port())],
            connect: vec![endpoint(port)],
            domain_id: 0,
        },
        "loopback_b",
    )
    .unwrap();
    let received = rt.block_on(async {
        let publisher = a
            .node
            .advertise::<geometry_msgs::PoseStamped>("/uav/pose")
            .await
            .unwrap();
        let mut sub = b
            .node
            .subscribe::<geometry_msgs::PoseStamped>("/uav/pose")
            .await
            .unwrap();
        let msg = Ros2::pose_out(
            Stamp::new(1_700_000_000, 123).unwrap(),
            "world",
            [1.0, 2.0, 3.0],
            0.5,
        );
        // Discovery takes a moment: publish until the subscriber has one (bounded).
        let deadline = Instant::now() + Duration::from_secs(15);
        loop {
            publisher.publish(&msg).await.unwrap();
            if let Ok(Ok(m)) = tokio::time::timeout(Duration::from_millis(200), sub.next()).await {
                return Some(m);
            }
            if Instant::now() > deadline {
                return None;
            }
        }
    });
    let m = received.expect("no message within 15 s");
    let raw = Ros2::pose_in(&m);
    assert_eq!(raw.stamp, Some(Stamp::new(1_700_000_000, 123).unwrap()));
    assert_eq!(raw.position, [1.0, 2.0, 3.0]);
    assert!((raw.target().unwrap().1 - 0.5).abs() < 1e-12);
}

/// Kills the child processes when the test ends, however it ends.
struct Children(Vec<Child>);

impl Drop for Children {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Also the odometry input: the simulated robot publishes `nav_msgs/Odometry` (pose and body
/// twist), the controller reads it instead of estimating the velocities.
#[test]
fn controller_and_simulated_robot_processes_close_the_loop_over_ros2() {
    let (p_sim, p_ctl) = (free_port(), free_port());
    let (sim_log, ctl_log) = (log_file("sim"), log_file("controller"));
    let spawn = |bin: &str, listen: u16, connect: &[u16], log: &PathBuf| {
        let mut c = Command::new(bin);
        c.args([
            "--transport",
            "ros2",
            "--scenario",
            "pose-ardrone",
            "--duration",
            "60",
            "--odometry-topic",
            "/{agent}/odom",
            "--zenoh-listen",
            &endpoint(listen),
        ]);
        for p in connect {
            c.args(["--zenoh-connect", &endpoint(*p)]);
        }
        c.stdout(Stdio::null())
            .stderr(std::fs::File::create(log).unwrap())
            .spawn()
            .unwrap()
    };
    let mut children = Children(Vec::new());
    children.0.push(spawn(
        env!("CARGO_BIN_EXE_denmpc-ros-sim"),
        p_sim,
        &[],
        &sim_log,
    ));
    wait_for_listener(p_sim, "the simulated robot");
    children.0.push(spawn(
        env!("CARGO_BIN_EXE_denmpc-ros"),
        p_ctl,
        &[p_sim],
        &ctl_log,
    ));
    wait_for_listener(p_ctl, "the controller");
    let rt = runtime();
    let me = connect(
        &rt,
        &ZenohOptions {
            listen: vec![endpoint(free_port())],
            connect: vec![endpoint(p_sim), endpoint(p_ctl)],
            domain_id: 0,
        },
        "e2e_check",
    )
    .unwrap();
    let target = [0.8, -0.4, 1.9];
    let pose = Arc::new(Mutex::new(None::<[f64; 3]>));
    let status = Arc::new(Mutex::new(String::new()));
    let result = rt.block_on(async {
        let target_pub = me
            .node
            .advertise::<geometry_msgs::PoseStamped>("/uav/desiredpose")
            .await
            .unwrap();
        let mut pose_sub = me
            .node
            .subscribe::<geometry_msgs::PoseStamped>("/uav/pose")
            .await
            .unwrap();
        let mut status_sub = me
            .node
            .subscribe::<std_msgs::String>("/denmpc/status")
            .await
            .unwrap();
        let (p, s) = (Arc::clone(&pose), Arc::clone(&status));
        tokio::spawn(async move {
            while let Ok(m) = pose_sub.next().await {
                *p.lock().unwrap() = Some(Ros2::pose_in(&m).position);
            }
        });
        tokio::spawn(async move {
            while let Ok(m) = status_sub.next().await {
                *s.lock().unwrap() = m.data;
            }
        });
        let msg = Ros2::pose_out(Stamp::now(), "world", target, 0.0);
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(45) {
            // Until the controller has it (it logs nothing here): cheap to repeat.
            target_pub.publish(&msg).await.unwrap();
            tokio::time::sleep(Duration::from_millis(250)).await;
            let d = pose.lock().unwrap().map(|q| {
                (0..3)
                    .map(|i| (q[i] - target[i]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            });
            if d.is_some_and(|d| d < 0.05) {
                return Ok(start.elapsed());
            }
        }
        Err(format!(
            "pose {:?}, status {:?}",
            pose.lock().unwrap(),
            status.lock().unwrap()
        ))
    });
    let took = result.unwrap_or_else(|e| {
        let tail = |p: &PathBuf| {
            let text = std::fs::read_to_string(p).unwrap_or_default();
            let lines: Vec<&str> = text.lines().collect();
            lines[lines.len().saturating_sub(20)..].join("\n")
        };
        panic!(
            "the robot did not reach the target over ROS 2 within 45 s: {e}\n\
             simulated robot's stderr (end):\n{}\ncontroller's stderr (end):\n{}",
            tail(&sim_log),
            tail(&ctl_log)
        )
    });
    drop(children);
    for p in [&sim_log, &ctl_log] {
        let _ = std::fs::remove_file(p);
    }
    let st = status.lock().unwrap().clone();
    assert!(
        st.contains("agents=uav") && st.contains("timeout=-"),
        "status {st:?}"
    );
    eprintln!("ROS 2 closed loop: within 0.05 m after {took:?}; status {st}");
}
