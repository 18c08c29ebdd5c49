//! Fuzz target `gpkg_wkb`: see `orchard_fuzz::harness::gpkg_wkb`.

fn main() {
    afl::fuzz!(|data: &[u8]| {
        let _ = orchard_fuzz::harness::gpkg_wkb(data);
    });
}
