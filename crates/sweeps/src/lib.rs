//! uavbeam-sweeps: replay recorded beam sweeps of any array and codebook (SPEC §10) — the file format, the causal dataset front end, calibration from the data, the codebook schemes and their power-loss scoring.
pub mod calibrate;
pub mod codebook;
pub mod format;
pub mod frontend;
pub mod replay;
pub mod schemes;
pub mod score;
