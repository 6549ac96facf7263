//! The checkpoint codec of algorithm state: postcard bytes, and the restore of its parts —
//! network parameters, optimiser states, shot generators, per-agent counts — each checked
//! against the networks the algorithm was built with, so a checkpoint of another shape is a
//! [`CheckpointError::Shape`], never a half-restored algorithm that fails later.
//!
//! Streams of networks that sample (finite shots) are seeded here too ([`seed_shots`]), so
//! every algorithm starts and restores its shot generators one way.

use qpolicy::Policy;
use rand_chacha::ChaCha8Rng;

use crate::TrainError;
use crate::checkpoint::CheckpointError;

/// Encode algorithm state (postcard).
pub(crate) fn encode<T: serde::Serialize>(value: &T) -> Result<Vec<u8>, TrainError> {
    let mut out = Vec::new();
    encode_into(value, &mut out)?;
    Ok(out)
}

/// Append the postcard encoding of algorithm state to `out`.
pub(crate) fn encode_into<T: serde::Serialize>(
    value: &T,
    out: &mut Vec<u8>,
) -> Result<(), TrainError> {
    Ok(crate::checkpoint::postcard_into(value, out)?)
}

/// Decode algorithm state (postcard).
pub(crate) fn decode<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, TrainError> {
    postcard::from_bytes(bytes).map_err(|e| CheckpointError::Decode(e.to_string()).into())
}

/// Refuse a checkpoint holding `found` of `what` (`agents`, `actors`, …) where the algorithm
/// has `expected`.
pub fn check_count(what: &str, found: usize, expected: usize) -> Result<(), CheckpointError> {
    if found != expected {
        return Err(CheckpointError::Shape(format!(
            "{found} {what}, expected {expected}"
        )));
    }
    Ok(())
}

/// Restore `net`'s parameters from a checkpoint.
pub fn restore_params<P: Policy + ?Sized>(
    net: &mut P,
    params: &[f64],
) -> Result<(), CheckpointError> {
    net.set_params(params)
        .map_err(|e| CheckpointError::Shape(e.to_string()))
}

/// Restore every network's parameters (`nets` and `params` one for one).
pub fn restore_all_params<'a, P: Policy + 'a>(
    nets: impl ExactSizeIterator<Item = &'a mut P>,
    params: &[Vec<f64>],
    what: &str,
) -> Result<(), CheckpointError> {
    check_count(what, params.len(), nets.len())?;
    for (net, p) in nets.zip(params) {
        restore_params(net, p)?;
    }
    Ok(())
}

/// Restore `net`'s shot generator: a network that samples needs one, a network that does not
/// takes none.
pub fn restore_shots<P: Policy + ?Sized>(
    net: &mut P,
    rng: Option<ChaCha8Rng>,
) -> Result<(), CheckpointError> {
    match (rng, net.rng_state().is_some()) {
        (Some(r), true) => {
            net.set_rng_state(r);
            Ok(())
        }
        (None, false) => Ok(()),
        _ => Err(CheckpointError::Shape(
            "the checkpoint's shot generators do not fit the networks (shots)".into(),
        )),
    }
}

/// A network that samples (finite shots) draws from stream `stream` of `seed`; others ignore
/// it.
pub fn seed_shots<P: Policy + ?Sized>(net: &mut P, seed: u64, stream: u64) {
    if net.rng_state().is_some() {
        net.set_rng_state(mdrl::stream_rng(seed, stream));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdrl::LinearQ;

    #[test]
    fn restores_refuse_another_shape() {
        let mut net = LinearQ::random(2, 3, &mut mdrl::stream_rng(1, 0));
        let n = net.params().len();
        restore_params(&mut net, &vec![0.5; n]).expect("fits");
        assert!(net.params().iter().all(|&p| p == 0.5));
        assert!(matches!(
            restore_params(&mut net, &vec![0.5; n + 1]),
            Err(CheckpointError::Shape(_))
        ));
        // LinearQ samples nothing: no generator restores, one is refused
        restore_shots(&mut net, None).expect("none for none");
        assert!(restore_shots(&mut net, Some(mdrl::stream_rng(0, 0))).is_err());
        assert_eq!(
            check_count("actors", 2, 3).map_err(|e| e.to_string()),
            Err(CheckpointError::Shape("2 actors, expected 3".into()).to_string())
        );
        let mut nets = [net.clone(), net];
        assert!(restore_all_params(nets.iter_mut(), &[vec![0.0; n]], "actors").is_err());
        restore_all_params(nets.iter_mut(), &[vec![0.0; n], vec![1.0; n]], "actors")
            .expect("two for two");
        assert_eq!(nets[1].params(), &vec![1.0; n][..]);
    }
}
