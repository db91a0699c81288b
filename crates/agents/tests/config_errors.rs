//! Every key of every config section, given a value of the wrong type through `--set`, is
//! refused with an error naming the full key (issue 17: serde's messages lost it); the errors
//! about the algorithm come from the registry, whatever the number of algorithms.

use agents::td3::Td3Config;
use agents::Config;

/// A config's TD3 settings (the registry's generic accessor: TD3 adds nothing to `Config`).
fn td3(cfg: &Config) -> &Td3Config {
    cfg.algorithm.settings::<Td3Config>().unwrap()
}

const ADHDP: &str = include_str!("../../../configs/ch2-adhdp-cartpole.toml");
const SAC: &str = include_str!("../../../configs/ch3-sac-spacecraft.toml");
const TD3: &str = include_str!("../../../configs/ch3-td3-spacecraft.toml");
const EULER: &str = include_str!("../../../configs/ch2-adhdp-spacecraft.toml");

fn refused_naming(base: &str, key: &str, value: &toml::Value) {
    // a value of another type than the key's: a string for a table, else a table
    let wrong = match value {
        toml::Value::Table(_) => "\"x\"".to_string(),
        _ => "{ bad = 1 }".to_string(),
    };
    let set = format!("{key}={wrong}");
    match Config::from_toml(base, std::slice::from_ref(&set)) {
        Ok(_) => panic!("--set {set} was accepted"),
        Err(e) => {
            let msg = e.to_string();
            assert!(
                msg.contains(key),
                "--set {set}: `{msg}` does not name {key}"
            );
            assert!(!msg.contains('\n'), "{msg}");
        }
    }
}

#[test]
fn a_wrong_typed_value_is_refused_naming_its_full_key() {
    let mut n = 0;
    for (base, section) in [
        (ADHDP, "adhdp"),
        (SAC, "sac"),
        (TD3, "td3"),
        (ADHDP, "record"),
    ] {
        let cfg = Config::from_toml(base, &[]).unwrap();
        let table = match section {
            "adhdp" => toml::Table::try_from(cfg.adhdp().unwrap()).unwrap(),
            "sac" => toml::Table::try_from(cfg.sac().unwrap()).unwrap(),
            "td3" => toml::Table::try_from(td3(&cfg)).unwrap(),
            _ => toml::Table::try_from(&cfg.record).unwrap(),
        };
        for (k, v) in table {
            refused_naming(base, &format!("{section}.{k}"), &v);
            n += 1;
        }
    }
    for base in [ADHDP, EULER] {
        let cfg = Config::from_toml(base, &[]).unwrap();
        let table = toml::Table::try_from(&cfg.plant).unwrap();
        for (k, v) in table {
            if k == "kind" {
                continue; // refused on its own: "plant.kind cannot be overridden"
            }
            refused_naming(base, &format!("plant.{k}"), &v);
            n += 1;
        }
    }
    assert!(n > 60, "{n} keys");
}

#[test]
fn a_set_value_that_is_not_toml_is_an_error_not_a_string() {
    let e = Config::from_toml(ADHDP, &["adhdp.gamma=[1,".into()])
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("adhdp.gamma") && e.contains("not a TOML value"),
        "{e}"
    );
    // a bare word is still a string (semi-gradient needs no quotes)
    let c = Config::from_toml(ADHDP, &["adhdp.form=semi-gradient".into()]).unwrap();
    assert_eq!(
        toml::Value::try_from(c.adhdp().unwrap().form)
            .unwrap()
            .as_str(),
        Some("semi-gradient")
    );
    let e = Config::from_toml(ADHDP, &["adhdp.episodes=-5".into()])
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("adhdp.episodes"), "{e}");
}

fn error(base: &str, sets: &[&str]) -> String {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let e = Config::from_toml(base, &sets).err().unwrap().to_string();
    assert!(!e.contains('\n'), "{e}");
    e
}

#[test]
fn the_algorithm_errors_name_every_registered_algorithm() {
    let names: Vec<&str> = agents::ALGORITHMS.iter().map(|e| e.name).collect();
    assert_eq!(names, ["adhdp", "sac", "td3", "ppo"]);
    assert_eq!(
        error(SAC, &["algorithm=a2c"]),
        r#"config: algorithm = "a2c" is not supported; use "adhdp", "sac", "td3" or "ppo""#
    );
    assert_eq!(
        error(SAC, &["algorithm=3"]),
        r#"config: algorithm = 3 is not supported; use "adhdp", "sac", "td3" or "ppo""#
    );
    assert_eq!(
        error(&SAC.replace("algorithm = \"sac\"", ""), &[]),
        r#"config: `algorithm` is missing; set algorithm = "adhdp""#
    );
    assert_eq!(
        error(SAC, &["oops.x=1"]),
        "config: `oops` is not a known key (expected one of algorithm, seed, plant, adhdp, sac, td3, ppo, record)"
    );
    // every section but the chosen one's is refused, naming it
    for (base, name) in [(ADHDP, "adhdp"), (SAC, "sac"), (TD3, "td3")] {
        for other in names.iter().filter(|&&o| o != name) {
            assert_eq!(
                error(base, &[&format!("{other}.gamma=0.9")]),
                format!(
                    "config: [{other}] is set but algorithm = \"{name}\"; remove [{other}] or change algorithm"
                )
            );
        }
    }
}

#[test]
fn td3s_settings_are_checked_one_line_each() {
    assert_eq!(error(TD3, &["td3.lr=-1.0"]), "td3.lr = -1 must be > 0");
    assert_eq!(
        error(TD3, &["td3.policy_delay=0"]),
        "td3.policy_delay must be at least 1"
    );
    assert_eq!(
        error(TD3, &["td3.net_arch=[400, 0]"]),
        "td3.net_arch = [400, 0]: every hidden width must be at least 1, e.g. [400, 300]"
    );
    assert_eq!(
        error(TD3, &["td3.target_noise_clip=-0.1"]),
        "td3.target_noise_clip = -0.1 must be ≥ 0"
    );
    assert_eq!(
        error(TD3, &["plant.preset=cartpole-discrete"]),
        "plant.preset: TD3 needs a continuous action; use cartpole-continuous or a spacecraft"
    );
    assert_eq!(
        error(TD3, &["record.reference_episodes=[1]"]),
        "record.reference_episodes: TD3 records its reference batches at td3.reference_steps; remove it"
    );
    let e = error(TD3, &["td3.net_arch=[4000000, 4000000]"]);
    assert!(e.starts_with("td3.net_arch: networks of "), "{e}");
    // SB3's defaults where the file says nothing
    let cfg = Config::from_toml(
        "algorithm = \"td3\"\n[plant]\npreset = \"spacecraft-quat-ch3\"",
        &[],
    )
    .unwrap();
    assert_eq!(td3(&cfg), &Td3Config::default());
    assert_eq!(cfg.gamma(), 0.99);
    assert!(!cfg.episodic_references());
    assert_eq!(
        cfg.to_json()["td3"]["net_arch"],
        serde_json::json!([400, 300])
    );
}

#[test]
fn configs_compare_by_their_settings() {
    let a = Config::from_toml(TD3, &[]).unwrap();
    assert_eq!(a, Config::from_toml(TD3, &[]).unwrap());
    assert_eq!(a, a.clone());
    assert_ne!(a, Config::from_toml(TD3, &["td3.tau=0.01".into()]).unwrap());
    assert_ne!(a, Config::from_toml(SAC, &[]).unwrap());
    assert!(Config::from_toml(ADHDP, &[]).unwrap().episodic_references());
    assert!(!Config::from_toml(SAC, &[]).unwrap().episodic_references());
}
