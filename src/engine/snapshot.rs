//! Snapshots for checkpoints: the exact [`State`] of a run as a versioned,
//! checksummed record (see [`super::codec`]), led by a key of the run's
//! settings so that a snapshot is only ever restored into the run it was
//! taken from. Nothing but the state is in it: the workspace is rebuilt on
//! restore and wall-clock counters stay outside.

use super::codec;
use super::particles::Particles;
use super::state::State;

const MAGIC: &[u8; 4] = b"GSWS";

/// Version of the snapshot format; a snapshot of another version is refused
/// with a message that names both (3: the serialised [`State`]; 2 was a
/// hand-written layout that held wall-clock timings).
pub const SNAPSHOT_VERSION: u32 = 3;

/// The snapshot of `state` of the run whose settings have key `run_key`.
pub fn encode(state: &State, run_key: u64) -> Vec<u8> {
    codec::encode(MAGIC, SNAPSHOT_VERSION, &(run_key, state))
}

/// The state in `bytes` (a [`encode`]d snapshot) of the run whose
/// settings have key `run_key`, its grains' constant properties taken from
/// `grains` (the same grains built afresh): an error if it is damaged, of
/// another format version, or of another run.
pub fn decode(bytes: &[u8], run_key: u64, grains: Particles) -> Result<State, String> {
    let (key, mut state): (u64, State) = codec::decode(bytes, MAGIC, SNAPSHOT_VERSION)?;
    if key != run_key {
        return Err("it belongs to another configuration".into());
    }
    let n = grains.len();
    state.grains.take_properties(grains);
    state.check(n)?;
    Ok(state)
}
