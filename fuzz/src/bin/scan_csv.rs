//! Fuzz target `scan_csv`: see `orchard_fuzz::harness::scan_csv`.

fn main() {
    afl::fuzz!(|data: &[u8]| {
        let _ = orchard_fuzz::harness::scan_csv(data);
    });
}
