fn main() {
    println!("hamlet");
}
