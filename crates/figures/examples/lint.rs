//! The figure lint over directories of figures: every SVG below each DIR, what is wrong with it.
//! `cargo run -p figures --release --example lint -- DIR...`; exits 1 when anything is found.

fn main() -> std::io::Result<()> {
    let mut any = 0usize;
    let mut by_rule = std::collections::BTreeMap::<&str, usize>::new();
    for d in std::env::args().skip(1) {
        for (f, found) in figures::lint::lint_dir(std::path::Path::new(&d))? {
            for x in &found {
                println!("{}: {x}", f.display());
                *by_rule.entry(x.rule).or_default() += 1;
            }
            any += 1;
        }
    }
    eprintln!("{any} figures with findings; {by_rule:?}");
    std::process::exit(i32::from(any > 0));
}
