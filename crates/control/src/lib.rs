//! Ramp metering control (under construction).
