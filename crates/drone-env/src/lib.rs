//! placeholder: the environment comes with issue 4; api.rs and record.rs are the contracts.
pub mod api;
pub mod record;
pub use api::{MultiAgentEnv, Step, StepInfo, StepMetrics};
pub use record::{EpisodeRecord, Frame, WorldInfo};
