//! Tests of the admittance module.
