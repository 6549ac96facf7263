//! placeholder: the trainer comes with issue 5; recorder.rs is the contract.
pub mod recorder;
pub use recorder::{Recorder, RecorderError};
