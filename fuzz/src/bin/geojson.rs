//! Fuzz target `geojson`: see `orchard_fuzz::harness::geojson`.

fn main() {
    afl::fuzz!(|data: &[u8]| {
        let _ = orchard_fuzz::harness::geojson(data);
    });
}
