//! Renders one sample of every figure kind into a directory (default `target/figures-gallery`),
//! for looking at: `cargo run -p figures --release --example gallery -- DIR`, and for the
//! figure lint (`cargo run -p figures --release --example lint -- DIR`).

use std::path::PathBuf;

fn main() -> Result<(), figures::FigureError> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or("target/figures-gallery".into()),
    );
    figures::gallery::gallery(&dir)?;
    println!("wrote figures to {}", dir.display());
    Ok(())
}
