//! The options that set a part of the scenario and the scenario TOML files speak one language: an option's
//! declared config path is the key path of a scenario TOML document, and the option has that key's name, with
//! the two exceptions below (each with its reason).

use quadgym_env_core::Scenario;
use quadgym_env_core::options::OPTIONS;

/// Options named otherwise than their scenario key, and why.
const RENAMED_FOR_THE_ENV: [(&str, &str, &str); 2] = [
    (
        "episode_secs",
        "duration_secs",
        "an env truncates episodes; a scenario is one benchmark run",
    ),
    (
        "scenario_seed",
        "seed",
        "`seed` is reset()'s argument in gymnasium; the scenario seed is another one",
    ),
];

fn lookup<'a>(table: &'a toml::Table, path: &str) -> Option<&'a toml::Value> {
    let mut parts = path.split('.');
    let mut value = table.get(parts.next()?)?;
    for part in parts {
        value = value.as_table()?.get(part)?;
    }
    Some(value)
}

#[test]
fn options_that_set_the_scenario_have_its_toml_keys() {
    // A full-model scenario, so that `[model]` holds the motor time constant.
    let scenario = Scenario::preset("paper-a").expect("preset");
    let text = scenario.to_toml_string().expect("serialise").replace(
        "[model]\ntype = \"reduced\"",
        "[model]\ntype = \"full\"\nmotor_time_constant_secs = 0.02",
    );
    let document: toml::Table = toml::from_str(&text).expect("scenario TOML");
    Scenario::from_toml_str(&text).expect("the edited scenario still loads");
    let mut scenario_options = Vec::new();
    for option in OPTIONS {
        if option.config_path.is_empty() || lookup(&document, option.config_path).is_none() {
            continue;
        }
        scenario_options.push(option.key);
        let key = option.config_path.rsplit('.').next().unwrap_or_default();
        match RENAMED_FOR_THE_ENV
            .iter()
            .find(|(o, _, _)| *o == option.key)
        {
            Some((_, scenario_key, _)) => assert_eq!(key, *scenario_key, "{}", option.key),
            None => assert_eq!(
                option.key, key,
                "option `{}` sets the scenario's `{}`: one name for both",
                option.key, option.config_path
            ),
        }
    }
    for expected in [
        "model",
        "motor_time_constant_secs",
        "params",
        "physics_dt_secs",
        "control_decimation",
        "episode_secs",
        "reference",
        "wind",
        "scenario_seed",
    ] {
        assert!(
            scenario_options.contains(&expected),
            "{expected} should map into the scenario: {scenario_options:?}"
        );
    }
}
