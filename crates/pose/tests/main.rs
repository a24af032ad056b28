//! Integration tests of the pose stage, in one harness.

mod fits;
