//! The twin in a live loop: an external motion-cueing algorithm streams 8-DOF commands over
//! UDP and the twin stands in for the machine, replying with its measured state each tick.
//!
//! - [`packet`]: the versioned wire format (binary little-endian, or JSON), decoded with
//!   every field checked: a malformed datagram is a counted drop, never a panic.
//! - [`server`]: the session loop, paced to the wall clock at the physics rate or in lockstep,
//!   with a watchdog, sequence accounting, and the run it produced.
//! - [`sender`]: a client that streams a command trace (tests, demos).
//! - [`stats`]: what a session counts and measures.
//!
//! Frames, units and DOF order are those of `cueing` (x forward, y left, z up; SI; DOFs
//! `rail_x rail_y x y z roll pitch yaw`).

pub mod packet;
pub mod sender;
pub mod server;
pub mod stats;

pub use packet::{Command, Encoding, Incoming, Malformed, State};
pub use sender::{send, SendReport, SendSettings, Stream};
pub use server::{serve, EndReason, LiveError, Mode, Pacing, ServeSettings, Session};
pub use stats::{PacketStats, Percentiles};
