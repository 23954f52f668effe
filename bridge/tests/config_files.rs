//! The example configurations in config/ parse and validate.

use bridge::config::Config;

#[test]
fn example_configs_parse() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config");
    for name in ["paper.toml", "ardupilot-sitl.toml"] {
        let c = Config::from_file(&root.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        if name == "paper.toml" {
            assert!(c.plant.is_some() && c.vehicles.is_empty());
        } else {
            assert_eq!(c.vehicles.len(), 5);
        }
    }
}
