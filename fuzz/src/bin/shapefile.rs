//! Fuzz target `shapefile`: see `orchard_fuzz::harness::shapefile`.

fn main() {
    afl::fuzz!(|data: &[u8]| {
        let _ = orchard_fuzz::harness::shapefile(data);
    });
}
