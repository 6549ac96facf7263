//! `cargo xtask device import`: an IBM fake-backend snapshot (`conf_*.json`, `props_*.json`)
//! converted into `devices/NAME.toml` by `qdevice::import_ibm` (no Python involved).

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// The `conf_*.json` and `props_*.json` among `paths` (files, or a folder holding both).
fn snapshot_files(paths: &[PathBuf]) -> Result<(PathBuf, PathBuf)> {
    let mut files = Vec::new();
    for p in paths {
        if p.is_dir() {
            for e in std::fs::read_dir(p).with_context(|| format!("reading {}", p.display()))? {
                files.push(e?.path());
            }
        } else {
            files.push(p.clone());
        }
    }
    let pick = |prefix: &str| -> Result<PathBuf> {
        let found: Vec<&PathBuf> = files
            .iter()
            .filter(|f| {
                f.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with(prefix) && n.ends_with(".json"))
            })
            .collect();
        match found.as_slice() {
            [one] => Ok((*one).clone()),
            [] => bail!("no {prefix}*.json among {paths:?}"),
            _ => bail!("several {prefix}*.json among {paths:?}: {found:?}"),
        }
    };
    Ok((pick("conf_")?, pick("props_")?))
}

/// `qiskit-ibm-runtime X.Y.Z` from the `qiskit_ibm_runtime-X.Y.Z.dist-info` folder beside
/// the package the snapshot lies in, if it lies in one.
fn detect_source(props: &Path) -> Option<String> {
    let abs = props.canonicalize().ok()?;
    let package = abs
        .ancestors()
        .find(|a| a.file_name().is_some_and(|n| n == "qiskit_ibm_runtime"))?;
    let site = package.parent()?;
    for e in std::fs::read_dir(site).ok()? {
        let name = e.ok()?.file_name().to_string_lossy().into_owned();
        if let Some(v) = name
            .strip_prefix("qiskit_ibm_runtime-")
            .and_then(|r| r.strip_suffix(".dist-info"))
        {
            return Some(format!("qiskit-ibm-runtime {v}"));
        }
    }
    None
}

/// Converts the snapshot in `paths` into `out_dir/NAME.toml`; returns the file written.
pub fn import(
    paths: &[PathBuf],
    name: &str,
    source: Option<String>,
    out_dir: &Path,
) -> Result<PathBuf> {
    let (conf, props) = snapshot_files(paths)?;
    let read =
        |p: &Path| std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()));
    let (conf_text, props_text) = (read(&conf)?, read(&props)?);
    let Some(source) = source.or_else(|| detect_source(&props)) else {
        bail!(
            "{} does not lie in an installed qiskit_ibm_runtime package: give --source \"PACKAGE VERSION\"",
            props.display()
        );
    };
    let (conf_name, props_name) = (conf.display().to_string(), props.display().to_string());
    let device = qdevice::import_ibm(&qdevice::Snapshot {
        conf: (&conf_name, &conf_text),
        props: (&props_name, &props_text),
        source: &source,
    })?;
    let header = format!(
        "# {} calibration snapshot of {}, converted by `cargo xtask device import` from\n\
         # {} and {} of {}\n# (licence Apache-2.0). Units: T1, T2 in µs; frequency in GHz; lengths in ns.\n",
        device.provenance.snapshot,
        device.provenance.backend,
        conf.file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned()),
        props
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned()),
        source
    );
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let out = out_dir.join(format!("{name}.toml"));
    std::fs::write(&out, header + &device.to_toml()?)
        .with_context(|| format!("writing {}", out.display()))?;
    Ok(out)
}
