//! Scenario arguments: a built-in name (the project's scenario files, embedded at build time),
//! a path to a TOML file, or a dict with the file's structure; plus `overrides`, a dict of
//! dotted keys as in `--set`. Everything is layered and validated by `drone_run::RunConfig`.

use std::path::Path;

use drone_run::{Override, RunConfig};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use crate::errors::value_error;

/// The project's scenario files (`scenarios/*.toml`), embedded so `"nominal"` resolves anywhere.
const BUILTIN: [(&str, &str); 3] = [
    ("nominal", include_str!("../../../scenarios/nominal.toml")),
    (
        "malfunction",
        include_str!("../../../scenarios/malfunction.toml"),
    ),
    ("smoke", include_str!("../../../scenarios/smoke.toml")),
];

/// Where overrides come from, in error messages (`overrides: key `a.b`: …`).
const OVERRIDES_ORIGIN: &str = "overrides";

/// Where the keys of a scenario given as a dict come from, in error messages.
const DICT_ORIGIN: &str = "scenario dict";

/// The names of the built-in scenarios.
#[pyfunction]
pub fn builtin_scenarios() -> Vec<&'static str> {
    BUILTIN.iter().map(|(name, _)| *name).collect()
}

/// The resolved configuration of `scenario` with `overrides` as TOML text (what a run writes
/// as `config.toml`).
#[pyfunction]
#[pyo3(signature = (scenario, overrides = None))]
pub fn resolve_scenario(
    scenario: &Bound<'_, PyAny>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    run_config(scenario, overrides)?
        .to_toml_string()
        .map_err(value_error)
}

/// The validated run configuration of a scenario argument and its overrides.
pub fn run_config(
    scenario: &Bound<'_, PyAny>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<RunConfig> {
    let overrides = overrides
        .map(parse_overrides)
        .transpose()?
        .unwrap_or_default();
    if let Ok(dict) = scenario.cast::<PyDict>() {
        // the dict's leaves become overrides on the built-in defaults, so errors name the key
        // (`scenario dict: key `env.world.colour`: …`) rather than a line of generated text
        let table: toml::Table = pythonize::depythonize(dict.as_any())
            .map_err(|e| value_error(format!("{DICT_ORIGIN}: {e}")))?;
        let mut layers = Vec::new();
        flatten(&table, "", &mut layers);
        layers.extend(overrides);
        return RunConfig::from_str_with("", DICT_ORIGIN, "custom", &layers).map_err(value_error);
    }
    let name: String = if let Ok(s) = scenario.cast::<PyString>() {
        s.to_str()?.to_owned()
    } else if let Ok(p) = scenario.extract::<std::path::PathBuf>() {
        p.to_string_lossy().into_owned()
    } else {
        return Err(PyValueError::new_err(format!(
            "scenario must be a built-in name ({}), a path to a TOML file or a dict, got {}",
            builtin_scenarios().join(", "),
            scenario.get_type().name()?
        )));
    };
    if let Some((_, text)) = BUILTIN.iter().find(|(n, _)| *n == name) {
        let origin = format!("scenarios/{name}.toml (built in)");
        return RunConfig::from_str_with(text, &origin, &name, &overrides).map_err(value_error);
    }
    let path = Path::new(&name);
    if !path.is_file() {
        return Err(PyValueError::new_err(format!(
            "unknown scenario `{name}`: expected a built-in name ({}) or the path of a TOML file",
            builtin_scenarios().join(", ")
        )));
    }
    RunConfig::load(path, &overrides).map_err(value_error)
}

/// `{"train.epochs": 20, …}` → `--set`-style overrides (values converted as TOML values).
/// Dotted-key overrides from a dict (`{"train.epochs": 300}`), values as TOML.
pub fn parse_overrides(dict: &Bound<'_, PyDict>) -> PyResult<Vec<Override>> {
    dict.iter()
        .map(|(k, v)| {
            let key: String = k.extract().map_err(|_| {
                PyValueError::new_err(format!(
                    "overrides: keys must be dotted strings such as \"train.epochs\", got {k}"
                ))
            })?;
            let value: toml::Value = pythonize::depythonize(&v)
                .map_err(|e| value_error(format!("overrides: key `{key}`: {e} (value {v})")))?;
            Ok(Override {
                key,
                value,
                origin: OVERRIDES_ORIGIN.into(),
            })
        })
        .collect()
}

/// The leaves of `table` as overrides with dotted keys (arrays are values, not tables).
fn flatten(table: &toml::Table, prefix: &str, out: &mut Vec<Override>) {
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) if !t.is_empty() => flatten(t, &key, out),
            _ => out.push(Override {
                key,
                value: v.clone(),
                origin: DICT_ORIGIN.into(),
            }),
        }
    }
}
