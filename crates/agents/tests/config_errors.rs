//! Every key of every config section, given a value of the wrong type through `--set`, is
//! refused with an error naming the full key (issue 17: serde's messages lost it).

use agents::Config;

const ADHDP: &str = include_str!("../../../configs/ch2-adhdp-cartpole.toml");
const SAC: &str = include_str!("../../../configs/ch3-sac-spacecraft.toml");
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
    for (base, section) in [(ADHDP, "adhdp"), (SAC, "sac"), (ADHDP, "record")] {
        let cfg = Config::from_toml(base, &[]).unwrap();
        let table = match section {
            "adhdp" => toml::Table::try_from(cfg.adhdp().unwrap()).unwrap(),
            "sac" => toml::Table::try_from(cfg.sac().unwrap()).unwrap(),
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
