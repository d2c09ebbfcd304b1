//! Prints the ROS 2 type hash (RIHS01) the nodes announce for each type they know,
//! or for the types named on the command line:
//!
//!     cargo run -q -p msgs --example type_hash -- hsmm_msgs/msg/HsmmModel
fn main() {
    let named: Vec<String> = std::env::args().skip(1).collect();
    let types: Vec<String> = if named.is_empty() {
        msgs::type_hash::known_types().map(String::from).collect()
    } else {
        named
    };
    let mut failed = false;
    for t in types {
        match msgs::type_hash::type_hash(&t) {
            Ok(hash) => println!("{t} {hash}"),
            Err(e) => {
                eprintln!("{e}");
                failed = true;
            }
        }
    }
    std::process::exit(i32::from(failed));
}
