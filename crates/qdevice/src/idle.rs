//! Idle relaxation ([`IdleNoise::Thermal`]): a native circuit scheduled on its device, and
//! thermal relaxation on every layout qubit for every interval it waits in that schedule.
//!
//! **The schedule is Qiskit's**, so that Qiskit and Aer give an independent reference:
//! `ALAPScheduleAnalysis` with the backend's durations, then `PadDelay` — each gate as late as
//! possible, every measurement ending with the circuit ([`NativeCircuit::schedule`]). Gate
//! lengths are the calibrated ones (`rz` is virtual, length 0), a measurement lasts the
//! qubit's `readout_length_ns`. Walking the gates from the last, each starts (counted back
//! from the end) when the latest of its qubits is free, the measurements first; the circuit's
//! duration is the longest such chain, and forward times are that duration minus the
//! backward ones. As late as possible rather than as soon as possible because that is what
//! IBM's and Qiskit's own timing passes use (dynamical decoupling is padded on an ALAP
//! schedule): a qubit waits in `|0⟩` before its first gate rather than in a superposition
//! after its last, and all qubits are read out together at the end, as a device reads a shot.
//!
//! **Idle intervals** are the gaps between consecutive gates of a position and between its
//! last gate and its measurement — the `Delay`s `PadDelay` inserts. The wait before a
//! position's first gate is left out: thermal relaxation with excited-state population 0
//! leaves `|0⟩` unchanged, so Aer's channel on that delay is the identity (a qubit no gate
//! touches is skipped for the same reason). A virtual `rz` inside a gap changes nothing: it
//! commutes with the relaxation, and relaxations over `a` and `b` compose to one over `a + b`.
//!
//! **The channel** per interval of length `t` on qubit `q` is the gate relaxation of
//! [`crate::noise`] (`T2` truncated to `2·T1`, excited population 0: amplitude damping then
//! phase damping), placed before the gate that ends the interval, or at the end for the wait
//! before the measurement — what Aer's `RelaxationNoisePass` (which `NoiseModel.from_backend`
//! runs on every `Delay` of a scheduled circuit) appends to each delay.
//!
//! **Units.** Qiskit schedules in integer samples `dt` (`round(length / dt)`) and each delay
//! relaxes for `k·dt`; this schedule is in ns from the calibrated lengths. Every length of the
//! shipped devices is an integer multiple of the backend's `dt` (and of its pulse granularity,
//! so Qiskit's alignment passes move nothing; checked in `test_qiskit.py`), so the two agree to
//! floating-point rounding; a gap shorter than [`MIN_IDLE_NS`] is that rounding, not a wait.
//! A calibration file with lengths off the `dt` grid would be scheduled here without Qiskit's
//! rounding.

use crate::native::NativeOp;
use crate::noise::{add_gate_noise, add_idle_relaxation};
use crate::{
    Device, DeviceCircuit, DeviceError, LayoutChoice, LowerStep, Lowered, NativeCircuit,
    ReadoutModel,
};

/// Gaps at most this long (ns) are rounding of sums of lengths, not waits (a device's `dt` is
/// 0.2–4 ns).
pub const MIN_IDLE_NS: f64 = 1e-6;

/// Whether idle qubits relax (`[policy.quantum.device] idle`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum IdleNoise {
    /// Aer's `NoiseModel.from_backend` on the unscheduled circuit: noise after gates only.
    #[default]
    None,
    /// Thermal relaxation of every layout qubit for each interval it idles in the ALAP
    /// schedule (the module docs).
    Thermal,
}

/// One wait of a position in the schedule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdleInterval {
    /// The position (index into the layout).
    pub wire: usize,
    /// The native gate (`ops[i]`) that ends the wait, or `None` for the measurement.
    pub before: Option<usize>,
    /// Its length (ns).
    pub ns: f64,
}

/// A native circuit's as-late-as-possible schedule on its device (ns from the start).
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// Start of each native gate (`ops[i]`).
    pub start_ns: Vec<f64>,
    /// Length of each native gate (`rz`: 0).
    pub length_ns: Vec<f64>,
    /// Per position, when its measurement starts (`None`: not measured).
    pub measure_ns: Vec<Option<f64>>,
    /// Until the last measurement ends.
    pub duration_ns: f64,
    /// The waits relaxation applies to, in gate order (the measurement's last).
    pub idle: Vec<IdleInterval>,
}

impl Schedule {
    /// The total idle time of position `wire` (ns).
    pub fn idle_ns(&self, wire: usize) -> f64 {
        self.idle
            .iter()
            .filter(|g| g.wire == wire)
            .map(|g| g.ns)
            .sum()
    }
}

impl NativeCircuit {
    /// The calibrated length of native gate `op` (ns; `rz` 0).
    fn length_ns(&self, op: &NativeOp, device: &Device) -> Result<f64, DeviceError> {
        if let NativeOp::Rz { .. } = op {
            return Ok(0.0);
        }
        let qubits: Vec<usize> = op.wires().iter().map(|&p| self.layout[p]).collect();
        device
            .gate(op.name(), &qubits)
            .map(|g| g.length_ns)
            .ok_or_else(|| DeviceError::Uncalibrated {
                backend: device.provenance.backend.clone(),
                gate: op.name().to_string(),
                qubits,
            })
    }

    /// The ALAP schedule on `device` (the device it was compiled for; module docs).
    pub fn schedule(&self, device: &Device) -> Result<Schedule, DeviceError> {
        let length_ns = self
            .ops
            .iter()
            .map(|op| self.length_ns(op, device))
            .collect::<Result<Vec<f64>, _>>()?;
        let mut readout = vec![None; self.layout.len()];
        for &p in &self.measure {
            readout[p] = Some(device.qubits[self.layout[p]].readout_length_ns);
        }
        // backward: when (counted from the end) each position is next busy
        let mut busy_from: Vec<f64> = readout.iter().map(|r| r.unwrap_or(0.0)).collect();
        let mut end_from_end = vec![0.0; self.ops.len()];
        for (i, op) in self.ops.iter().enumerate().rev() {
            let wires = op.wires();
            let t0 = wires.iter().map(|&p| busy_from[p]).fold(0.0, f64::max);
            end_from_end[i] = t0 + length_ns[i];
            for &p in &wires {
                busy_from[p] = end_from_end[i];
            }
        }
        let duration_ns = busy_from.iter().copied().fold(0.0, f64::max);
        let start_ns: Vec<f64> = end_from_end.iter().map(|t| duration_ns - t).collect();
        let measure_ns: Vec<Option<f64>> = readout
            .iter()
            .map(|r| r.map(|len| duration_ns - len))
            .collect();
        let idle = self.idle_intervals(&start_ns, &length_ns, &measure_ns);
        Ok(Schedule {
            start_ns,
            length_ns,
            measure_ns,
            duration_ns,
            idle,
        })
    }

    /// The gaps between consecutive gates of each position and before its measurement.
    fn idle_intervals(
        &self,
        start_ns: &[f64],
        length_ns: &[f64],
        measure_ns: &[Option<f64>],
    ) -> Vec<IdleInterval> {
        let mut out = Vec::new();
        let mut push = |wire: usize, before: Option<usize>, ns: f64| {
            if ns > MIN_IDLE_NS {
                out.push(IdleInterval { wire, before, ns });
            }
        };
        let mut free_at: Vec<Option<f64>> = vec![None; self.layout.len()];
        for (i, op) in self.ops.iter().enumerate() {
            for p in op.wires() {
                if let Some(end) = free_at[p] {
                    push(p, Some(i), start_ns[i] - end);
                }
                free_at[p] = Some(start_ns[i] + length_ns[i]);
            }
        }
        for (p, (free, measure)) in free_at.iter().zip(measure_ns).enumerate() {
            if let (Some(end), Some(m)) = (free, measure) {
                push(p, None, m - end);
            }
        }
        out
    }

    /// The qsim circuit with Aer's channels after every native gate and, for
    /// [`IdleNoise::Thermal`], the relaxation of every idle interval (module docs).
    pub fn lower_noisy(&self, device: &Device, idle: IdleNoise) -> Result<Lowered, DeviceError> {
        let intervals = match idle {
            IdleNoise::None => Vec::new(),
            IdleNoise::Thermal => self.schedule(device)?.idle,
        };
        let relax = |c: &mut qsim::Circuit, before: Option<usize>| {
            intervals
                .iter()
                .filter(|g| g.before == before)
                .try_for_each(|g| {
                    let q = &device.qubits[self.layout[g.wire]];
                    add_idle_relaxation(c, g.wire, q, g.ns)
                })
        };
        self.lower_around(&mut |step, c| match step {
            LowerStep::Before(i, _) => relax(c, Some(i)),
            LowerStep::After(_, op) => add_gate_noise(c, op, &self.layout, device),
            LowerStep::End => relax(c, None),
        })
    }
}

impl DeviceCircuit {
    /// [`DeviceCircuit::new`] with Aer's gate noise, `readout` and the idle model `idle`
    /// ([`IdleNoise::None`]: exactly `DeviceCircuit::new(…, Some(readout))`).
    pub fn with_idle(
        logical: &qsim::Circuit,
        device: &Device,
        layout: &LayoutChoice,
        readout: ReadoutModel,
        idle: IdleNoise,
    ) -> Result<DeviceCircuit, DeviceError> {
        let mut dc = DeviceCircuit::new(logical, device, layout, Some(readout))?;
        if idle == IdleNoise::Thermal {
            dc.lowered = dc.native.lower_noisy(device, idle)?;
        }
        Ok(dc)
    }
}
