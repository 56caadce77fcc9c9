//! Simulated world's processes for uavbeam (UAV peer, front-end emulator).
//! Filled by the simulator issue; the models they use (motion, sensors,
//! channel) live in the `uavbeam` library so experiments share them.
