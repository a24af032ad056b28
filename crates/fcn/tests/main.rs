//! Integration tests of the network crate, in one harness.

mod online;
