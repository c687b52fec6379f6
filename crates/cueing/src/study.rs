//! Studies (filled next).
