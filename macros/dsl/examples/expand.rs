fn main() {
    let path = std::env::args().nth(1).expect("file");
    let src = std::fs::read_to_string(path).unwrap();
    println!("{}", denmpc_dsl::expand_file(&src).unwrap());
}
