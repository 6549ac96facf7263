//! The air-to-ground link budget: path loss, SNR, the rate model and the coverage radius.

use crate::scenario::LinkConfig;

impl LinkConfig {
    /// Noise power `N0 = thermal + 10 log10(B) + NF`, dBm.
    pub fn noise_dbm(&self) -> f64 {
        self.thermal_noise_dbm_hz + 10.0 * libm::log10(self.bandwidth_hz) + self.noise_figure_db
    }

    /// Path loss `PL(d) = ref + coeff · log10(d) + oxygen · d`, dB, at 3-D distance `d` metres.
    pub fn path_loss_db(&self, d: f64) -> f64 {
        self.path_loss_ref_db + self.path_loss_log_coeff * libm::log10(d) + self.oxygen_db_per_m * d
    }

    /// `Pt + Gt + Gr − N0`: the SNR is this minus the path loss, dB.
    pub fn snr_budget_db(&self) -> f64 {
        self.tx_power_dbm + self.tx_gain_dbi + self.rx_gain_dbi - self.noise_dbm()
    }

    /// SNR in dB at 3-D distance `d` metres.
    pub fn snr_db(&self, d: f64) -> f64 {
        self.snr_budget_db() - self.path_loss_db(d)
    }

    /// Per-user rate `R = (B / n) · min(log2(1 + SNR), η_max)` in bit/s, for an SNR in dB and a
    /// drone serving `n ≥ 1` users.
    pub fn rate_bps(&self, snr_db: f64, n: usize) -> f64 {
        let eta = libm::log2(1.0 + libm::pow(10.0, snr_db / 10.0)).min(self.eta_max);
        self.bandwidth_hz / n as f64 * eta
    }

    /// Satisfaction `q = min(1, R / R_req)`.
    pub fn satisfaction(&self, rate_bps: f64) -> f64 {
        (rate_bps / self.rate_req_bps).min(1.0)
    }

    /// Horizontal radius at which the SNR equals `snr_min` for a drone at `altitude` metres;
    /// 0 when even directly below the drone the SNR is below the threshold.
    ///
    /// The path loss grows strictly with distance (validated), so this is a bisection on the
    /// 3-D distance; with the defaults it is ≈ 25.3 m at h = 20 m.
    pub fn coverage_radius_m(&self, altitude: f64) -> f64 {
        if self.snr_db(altitude) < self.snr_min_db {
            return 0.0;
        }
        let mut lo = altitude;
        let mut hi = altitude.max(1.0);
        while self.snr_db(hi) >= self.snr_min_db {
            hi *= 2.0;
            if hi > 1e12 {
                return f64::INFINITY;
            }
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if self.snr_db(mid) >= self.snr_min_db {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        (lo * lo - altitude * altitude).max(0.0).sqrt()
    }
}
