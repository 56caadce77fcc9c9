//! The array front end: measure a batch of beams, steer the data beam.
//!
//! `protocol` is the datagram format spoken with a front-end process
//! (`docs/frontend-protocol.md`). The `FrontEnd` trait and its simulator and
//! UDP implementations live here as well.

pub mod protocol;
