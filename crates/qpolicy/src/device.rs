//! `[policy.quantum.device]`: the quantum policy run on a calibrated device model
//! (`qdevice`, docs/devices.md) instead of the uniform `noise.*` model.
//!
//! ```toml
//! [policy.quantum.device]
//! name = "manila"        # a shipped device, "none", or a path to a calibration .toml
//! layout = "auto"        # or the physical qubits [q0, q1, …] of logical qubits 0, 1, …
//! idle = "none"          # Aer's model; "thermal": idle qubits relax over the schedule too
//! readout = "aer"        # Aer's symmetric readout error; "asymmetric": the snapshot's P(1|0), P(0|1)
//! ```
//!
//! With a device the policy's circuit is compiled to the device's native gates
//! ([`qdevice::compile`]), Aer's `NoiseModel.from_backend` channels go after every native gate
//! and Aer's (symmetric) readout error on every measured qubit
//! ([`qdevice::DeviceCircuit`] with [`qdevice::ReadoutModel::Aer`]; `readout = "asymmetric"`:
//! the snapshot's `P(1|0)` and `P(0|1)`, [`qdevice::ReadoutModel::Asymmetric`]); `idle = "thermal"` adds
//! thermal relaxation of every idle qubit over Qiskit's as-late-as-possible schedule of the
//! native circuit ([`qdevice::IdleNoise::Thermal`]). It runs on
//! [`qdevice::DeviceSimulator`] (qsim's Pauli-transfer density simulator) — forward, adjoint
//! gradients, parameter shift, finite differences and shot estimates. `name = "none"` is no
//! device: the policy is the one the rest of its configuration describes, bit for bit.

use std::fmt;
use std::path::Path;

use serde::de::{self, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use qdevice::{Device, DeviceCircuit, IdleNoise, LayoutChoice, ReadoutModel};

use crate::PolicyError;
use crate::config::{NoiseConfig, Precision, QuantumConfig};

/// The word of [`DeviceConfig::name`] that means "no device".
pub const NO_DEVICE: &str = "none";

/// Which physical qubits hold the logical ones.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum DeviceLayout {
    /// `"auto"`: the noise-aware layout `qdevice` chooses ([`LayoutChoice::Auto`]).
    #[default]
    Auto,
    /// `[q0, q1, …]`: logical qubit `k` on physical qubit `q_k` ([`LayoutChoice::Fixed`]).
    Fixed(Vec<usize>),
}

/// The binary (postcard) form of [`DeviceLayout`]; text formats use `"auto"` or the list.
#[derive(Serialize, Deserialize)]
enum LayoutBinary {
    Auto,
    Fixed(Vec<usize>),
}

impl Serialize for DeviceLayout {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match (s.is_human_readable(), self) {
            (true, DeviceLayout::Auto) => s.serialize_str("auto"),
            (true, DeviceLayout::Fixed(q)) => q.serialize(s),
            (false, DeviceLayout::Auto) => LayoutBinary::Auto.serialize(s),
            (false, DeviceLayout::Fixed(q)) => LayoutBinary::Fixed(q.clone()).serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for DeviceLayout {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        if !d.is_human_readable() {
            return Ok(match LayoutBinary::deserialize(d)? {
                LayoutBinary::Auto => DeviceLayout::Auto,
                LayoutBinary::Fixed(q) => DeviceLayout::Fixed(q),
            });
        }
        d.deserialize_any(LayoutVisitor)
    }
}

struct LayoutVisitor;

impl<'de> Visitor<'de> for LayoutVisitor {
    type Value = DeviceLayout;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("\"auto\" or a list of physical qubit indices [q0, q1, …]")
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<DeviceLayout, E> {
        if v == "auto" {
            Ok(DeviceLayout::Auto)
        } else {
            Err(E::invalid_value(de::Unexpected::Str(v), &self))
        }
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<DeviceLayout, A::Error> {
        let mut q = Vec::new();
        while let Some(x) = seq.next_element::<usize>()? {
            q.push(x);
        }
        Ok(DeviceLayout::Fixed(q))
    }
}

/// Relaxation of idle qubits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Idle {
    /// `"none"`: Aer's model, noise after gates only (default).
    #[default]
    None,
    /// `"thermal"`: also thermal relaxation of every layout qubit for each interval it idles
    /// in the native circuit's as-late-as-possible schedule ([`qdevice::IdleNoise::Thermal`]:
    /// Qiskit's `ALAPScheduleAnalysis` + `PadDelay`, Aer's relaxation on the delays).
    Thermal,
}

impl Idle {
    /// The idle model as `qdevice` takes it.
    pub fn model(self) -> IdleNoise {
        match self {
            Idle::None => IdleNoise::None,
            Idle::Thermal => IdleNoise::Thermal,
        }
    }
}

/// The readout error model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DeviceReadout {
    /// `"aer"`: `P(1|0) = P(0|1)` = the qubit's `readout_error`, what
    /// `NoiseModel.from_backend` builds for these backends (default).
    #[default]
    Aer,
    /// `"asymmetric"`: the calibration's `P(1|0)` (`p1_given_0`) and `P(0|1)` (`p0_given_1`).
    Asymmetric,
}

impl DeviceReadout {
    /// The readout model as `qdevice` takes it.
    pub fn model(self) -> ReadoutModel {
        match self {
            DeviceReadout::Aer => ReadoutModel::Aer,
            DeviceReadout::Asymmetric => ReadoutModel::Asymmetric,
        }
    }
}

/// `[policy.quantum.device]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeviceConfig {
    /// A shipped device (`manila`, `brisbane`, `torino`), `"none"` (no device), or a path to a
    /// calibration file (`devices/NAME.toml` format; a name containing `/` or ending in
    /// `.toml`), relative to the working directory.
    pub name: String,
    /// The layout (default `"auto"`).
    pub layout: DeviceLayout,
    /// Idle relaxation (default `"none"`).
    pub idle: Idle,
    /// The readout error model (absent: `"aer"`; absent, it is not written, so a device
    /// configuration without it keeps its text and hash).
    pub readout: Option<DeviceReadout>,
}

impl Default for DeviceConfig {
    fn default() -> Self {
        DeviceConfig {
            name: NO_DEVICE.to_string(),
            layout: DeviceLayout::Auto,
            idle: Idle::None,
            readout: None,
        }
    }
}

/// The `noise.*` keys, with their values in `n`, that differ from the noiseless default.
fn noise_keys_set(n: &NoiseConfig) -> Option<&'static str> {
    let d = NoiseConfig::default();
    [
        ("noise.depolarizing", n.depolarizing != d.depolarizing),
        (
            "noise.amplitude_damping",
            n.amplitude_damping != d.amplitude_damping,
        ),
        ("noise.phase_damping", n.phase_damping != d.phase_damping),
        ("noise.readout", n.readout != d.readout),
        ("noise.after", n.after != d.after),
    ]
    .into_iter()
    .find_map(|(k, set)| set.then_some(k))
}

fn device_error(key: &'static str, message: String) -> PolicyError {
    PolicyError::DeviceConfig { key, message }
}

impl DeviceConfig {
    /// Whether this names a device (not `"none"`).
    pub fn is_device(&self) -> bool {
        self.name != NO_DEVICE
    }

    /// The calibration: `None` for `"none"`, a shipped device, or the file at the path.
    pub fn load(&self) -> Result<Option<Device>, PolicyError> {
        if !self.is_device() {
            return Ok(None);
        }
        let loaded = if self.name.contains('/') || self.name.ends_with(".toml") {
            Device::load(Path::new(&self.name))
        } else {
            qdevice::shipped(&self.name)
        };
        loaded.map(Some).map_err(|e| {
            device_error(
                "device.name",
                format!(
                    "{e} (expected \"none\", a shipped device {:?}, or a path to a calibration \
                     .toml)",
                    qdevice::SHIPPED.map(|(n, _)| n)
                ),
            )
        })
    }

    /// The layout as `qdevice` takes it.
    pub fn layout_choice(&self) -> LayoutChoice {
        match &self.layout {
            DeviceLayout::Auto => LayoutChoice::Auto,
            DeviceLayout::Fixed(q) => LayoutChoice::Fixed(q.clone()),
        }
    }

    /// The readout model (absent: Aer's).
    pub fn readout_model(&self) -> ReadoutModel {
        self.readout.unwrap_or_default().model()
    }

    /// `logical` (the policy's circuit, without channels) on the device with Aer's gate noise,
    /// the readout model of [`Self::readout`] and the idle model of [`Self::idle`], or `None`
    /// for `"none"`.
    pub fn compile(&self, logical: &qsim::Circuit) -> Result<Option<DeviceCircuit>, PolicyError> {
        let Some(dev) = self.load()? else {
            return Ok(None);
        };
        let dc = DeviceCircuit::with_idle(
            logical,
            &dev,
            &self.layout_choice(),
            self.readout_model(),
            self.idle.model(),
        )
        .map_err(|e| self.layout_error(e))?;
        Ok(Some(dc))
    }

    /// A compile error blamed on `device.layout` (a layout that cannot hold the circuit) or,
    /// for anything else, on `device.name`.
    fn layout_error(&self, e: qdevice::DeviceError) -> PolicyError {
        use qdevice::DeviceError as E;
        match e {
            E::Layout { .. } | E::MissingEdge { .. } => device_error(
                "device.layout",
                format!(
                    "{e} (expected \"auto\" or as many distinct, connected physical qubits as \
                     the policy has qubits)"
                ),
            ),
            other => device_error("device.name", other.to_string()),
        }
    }

    /// What a device excludes in the rest of the quantum configuration, and what is not built
    /// (`config.device` is `self`). The calibration itself is checked by [`Self::load`] and
    /// the layout by [`Self::compile`].
    pub(crate) fn check_with(&self, config: &QuantumConfig) -> Result<(), PolicyError> {
        if !self.is_device() {
            return Ok(());
        }
        if let Some(key) = noise_keys_set(&config.noise) {
            return Err(device_error(
                key,
                format!(
                    "is set together with `device.name = \"{}\"`: the device's calibration is \
                     the noise model; remove `{key}` or set `device.name = \"none\"`",
                    self.name
                ),
            ));
        }
        if config.precision == Precision::F32 {
            return Err(device_error(
                "precision",
                "\"f32\" with a device: the device model runs the density-matrix simulator, \
                 which computes in f64 (expected \"f64\")"
                    .into(),
            ));
        }
        Ok(())
    }
}
