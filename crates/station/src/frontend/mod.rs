//! Front-end adapters of the core's `FrontEnd` port: the UDP client of a front-end process, its datagram protocol, the emulated front end fed by the SIM_STATE truth channel, and the slot-bounded wrapper the workers use.
pub mod emulated;
pub mod truth_channel;
pub mod protocol;
pub mod slot;
pub mod udp;
