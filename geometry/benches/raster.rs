//! Placeholder until the rasterizer benchmark lands.
fn main() {}
