//! Write a finished capability study's files again from its `capability.json` (after the
//! exporters changed, or into another folder): `capability.csv`, `capability.md` and the polars.
//!
//!     cargo run --release --example capability_render -- STUDY_DIR OUT_DIR TITLE

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, study, out, title] = args.as_slice() else {
        return Err("usage: capability_render STUDY_DIR OUT_DIR TITLE".into());
    };
    let path = std::path::Path::new(study).join("capability.json");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let c: dpmc::study::capability::Capability = serde_json::from_str(&text)?;
    for f in dpmc::study::capability::write(&c, std::path::Path::new(out), title)? {
        println!("{}", f.display());
    }
    Ok(())
}
