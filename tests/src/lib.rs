//! # tests: end-to-end suites
//!
//! Shared helpers of the end-to-end tests live here; the suites are in `tests/tests/`.
