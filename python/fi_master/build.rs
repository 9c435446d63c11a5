// The variadic FMI logger callback is a few lines of C (src/logger.c): stable Rust cannot
// define a variadic function.
fn main() {
    println!("cargo:rerun-if-changed=src/logger.c");
    cc::Build::new().file("src/logger.c").warnings(true).compile("fi_master_logger");
}
