//! The qemu-mps2 firmware's output, in one `no_std` place so that the
//! firmware and the host (`host/examples/board_fixture.rs`, which writes
//! what the firmware must print) cannot drift apart: `report` (event
//! lines, totals, the event digest) and `link` (gesture lines, and the
//! digests of every wire and CAN byte the firmware would send).
#![no_std]

pub mod link;
pub mod report;
