//! Assembling tiles into an orchard and writing its files.
//!
//! Files written by [`write_orchard`] into the output folder:
//! - `cloud.laz` (or `.las` / `.ply`): LAS 1.2 point format 3, 1 mm scale, 16-bit colour
//!   (8-bit values × 257), CRS EPSG:25833; classification is 1 (unclassified) everywhere: the
//!   truth is *not* in the cloud.
//! - `labels.bin`: per-point truth labels, see [`super::labels`].
//! - `blocks.shp` (+ `.shx`, `.dbf` with block_id,row,cultivar,trees, `.prj`) and
//!   `blocks.geojson`: the block polygons (rectangles around each block's 8 trees, 2.5 m wide).
//! - `truth_apples.csv`: apple_id,block_id,cultivar,x,y,z,radius_m,visible_fraction,n_points,mass_kg
//!   (centre in world coordinates; visible_fraction = share of the sphere surface seen from at
//!   least two views; n_points = points labelled with this apple; mass = volume × cultivar
//!   density × (1 + per-apple scatter)).
//! - `harvest.csv`: block_id,cultivar,apples,mass_kg,apples_visible25,mass_visible25_kg (every
//!   apple of the block, and those with visible_fraction ≥ 0.25).
//! - `meta.json`: seed, every parameter, counts per class, per-block traits and counts.
//!
//! Tiles are generated in parallel batches and streamed to the writers in tile order, so memory
//! holds a batch of tiles, not the whole orchard, and the bytes do not depend on the threads.

use super::labels::{self, APPLE_BASE, CLASS_NAMES, SHIFTED_BIT};
use super::scene::{Scene, TileSpec};
use super::tile::{generate_tile, TileResult, TileTraits};
use super::SynthParams;
use orchard_core::blocks::{Block, BlockSet};
use orchard_core::cloud::PointChunk;
use orchard_core::crs::Crs;
use orchard_core::{Error, Result};
use orchard_io::atomic::{AtomicFile, OutputDir};
use orchard_io::write::{CloudFileKind, CloudWriter, WriteOptions};
use orchard_io::write_polygons::{write_blocks_geojson, write_blocks_shapefile};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// EPSG code of the synthetic orchards (ETRS89 / UTM zone 33N).
pub const EPSG: u32 = 25833;

/// One apple of the truth (a row of `truth_apples.csv`).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct TruthApple {
    /// Apple id (from 1); its points carry label `1000 + apple_id`.
    pub apple_id: u32,
    /// Block id.
    pub block_id: String,
    /// Cultivar.
    pub cultivar: String,
    /// Centre easting, metres.
    pub x: f64,
    /// Centre northing, metres.
    pub y: f64,
    /// Centre height, metres.
    pub z: f64,
    /// Radius, metres.
    pub radius_m: f64,
    /// Share of the surface seen from ≥ 2 views, 0–1.
    pub visible_fraction: f64,
    /// Points of this apple in the cloud.
    pub n_points: u32,
    /// Mass, kg.
    pub mass_kg: f64,
}

/// One block of the harvest (a row of `harvest.csv`).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct HarvestRow {
    /// Block id.
    pub block_id: String,
    /// Cultivar.
    pub cultivar: String,
    /// All apples of the block.
    pub apples: u64,
    /// Their mass, kg.
    pub mass_kg: f64,
    /// Apples with visible_fraction ≥ 0.25.
    pub apples_visible25: u64,
    /// Their mass, kg.
    pub mass_visible25_kg: f64,
}

/// Per-block record in meta.json.
#[derive(Debug, Clone, Serialize)]
pub struct BlockMeta {
    /// Block id.
    pub block_id: String,
    /// Row number (from 1).
    pub row: usize,
    /// Cultivar.
    pub cultivar: String,
    /// Sampled traits.
    pub traits: TileTraits,
    /// Points of the tile (incl. ground, alleys, shifted copy).
    pub points: u64,
    /// Harvest apples.
    pub apples: u64,
    /// Apples with ≥ 1 point.
    pub apples_with_points: u64,
    /// Apples with visible_fraction ≥ 0.25.
    pub apples_visible25: u64,
    /// Crabapple fruits.
    pub crabapples: usize,
    /// Fallen apples on the ground.
    pub fallen_apples: usize,
}

/// Summary of a generated orchard (what meta.json holds).
#[derive(Debug, Clone, Serialize)]
pub struct Meta {
    /// Tool and version.
    pub generator: String,
    /// Run seed.
    pub seed: u64,
    /// Every parameter.
    pub params: SynthParams,
    /// CRS of all outputs.
    pub crs: String,
    /// Total points in the cloud.
    pub points: u64,
    /// Points per label class (apple points summed as "apple"; shifted copy as "shifted_copy").
    pub counts: BTreeMap<String, u64>,
    /// How labels.bin is encoded.
    pub labels_format: String,
    /// Per-block traits and counts.
    pub blocks: Vec<BlockMeta>,
}

/// A whole orchard in memory (for tests and small scenes; `write_orchard` streams instead).
#[derive(Debug, Clone)]
pub struct Orchard {
    /// All points, world coordinates.
    pub cloud: PointChunk,
    /// One label per point.
    pub labels: Vec<u32>,
    /// Block polygons.
    pub blocks: BlockSet,
    /// Truth apples.
    pub apples: Vec<TruthApple>,
    /// Harvest per block.
    pub harvest: Vec<HarvestRow>,
    /// The summary.
    pub meta: Meta,
}

/// Block id of a tile: `R<row>-B<block>`, both from 1.
pub fn block_id(spec: &TileSpec) -> String {
    format!("R{}-B{:02}", spec.row + 1, spec.block + 1)
}

struct Assembler {
    scene: Scene,
    next_apple: u32,
    apples: Vec<TruthApple>,
    harvest: Vec<HarvestRow>,
    blocks: Vec<Block>,
    block_meta: Vec<BlockMeta>,
    counts: BTreeMap<String, u64>,
    points: u64,
}

impl Assembler {
    fn new(p: &SynthParams) -> Self {
        Assembler {
            scene: Scene::new(p),
            next_apple: 1,
            apples: Vec::new(),
            harvest: Vec::new(),
            blocks: Vec::new(),
            block_meta: Vec::new(),
            counts: BTreeMap::new(),
            points: 0,
        }
    }

    /// Turns a tile into world points + final labels, and records its truth.
    fn take(&mut self, t: &TileResult) -> (PointChunk, Vec<u32>) {
        let p = &self.scene.p;
        let id = block_id(&t.spec);
        let cultivar = p.cultivars[t.traits.cultivar].name.clone();
        let base = self.next_apple;
        self.next_apple += t.apples.len() as u32;
        let n = t.points.len();
        let (chunk, labels) = self.world_points(t, base);
        self.count_labels(&labels);
        self.points += n as u64;
        let (h, with_points) = self.record_apples(t, base, &id, &cultivar);
        let block = self.block_polygon(t, &id, &cultivar);
        self.blocks.push(block);
        let s = &t.spec;
        self.block_meta.push(BlockMeta {
            block_id: id,
            row: s.row + 1,
            cultivar,
            traits: t.traits.clone(),
            points: n as u64,
            apples: h.apples,
            apples_with_points: with_points,
            apples_visible25: h.apples_visible25,
            crabapples: t.crabapples,
            fallen_apples: t.fallen_apples,
        });
        self.harvest.push(h);
        (chunk, labels)
    }

    /// The tile's points in world coordinates, spatially ordered, with the apple labels
    /// renumbered from `base` (the shifted-copy bit kept).
    fn world_points(&self, t: &TileResult, base: u32) -> (PointChunk, Vec<u32>) {
        let sc = &self.scene;
        let n = t.points.len();
        let mut chunk = PointChunk {
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            z: t.points.z.clone(),
            rgb: t.points.rgb.clone(),
        };
        for i in 0..n {
            let (e, nn) = sc.to_world(t.points.u[i], t.points.v[i]);
            chunk.x.push(e);
            chunk.y.push(nn);
        }
        let labels: Vec<u32> = t
            .points
            .label
            .iter()
            .map(|&l| {
                let shifted = l & SHIFTED_BIT;
                let core = l & !SHIFTED_BIT;
                if core >= APPLE_BASE {
                    (APPLE_BASE + base + (core - APPLE_BASE)) | shifted
                } else {
                    l
                }
            })
            .collect();
        spatial_order(chunk, labels, &t.points)
    }

    /// Counts the points of each class (apples together, shifted copies apart).
    fn count_labels(&mut self, labels: &[u32]) {
        for &l in labels {
            let key = if l & SHIFTED_BIT != 0 {
                "shifted_copy".to_string()
            } else if l >= APPLE_BASE {
                "apple".to_string()
            } else {
                CLASS_NAMES
                    .get(l as usize)
                    .unwrap_or(&"unknown")
                    .to_string()
            };
            *self.counts.entry(key).or_insert(0) += 1;
        }
    }

    /// Records the tile's apples (ids from `base`) as truth; returns the block's harvest row
    /// and how many apples have points.
    fn record_apples(
        &mut self,
        t: &TileResult,
        base: u32,
        id: &str,
        cultivar: &str,
    ) -> (HarvestRow, u64) {
        let sc = &self.scene;
        let mut h = HarvestRow {
            block_id: id.to_string(),
            cultivar: cultivar.to_string(),
            apples: 0,
            mass_kg: 0.0,
            apples_visible25: 0,
            mass_visible25_kg: 0.0,
        };
        let mut with_points = 0;
        for (k, a) in t.apples.iter().enumerate() {
            let (e, nn) = sc.to_world(a.centre[0], a.centre[1]);
            let truth = TruthApple {
                apple_id: base + k as u32,
                block_id: id.to_string(),
                cultivar: cultivar.to_string(),
                x: round(e, 4),
                y: round(nn, 4),
                z: round(a.centre[2], 4),
                radius_m: round(a.radius_m, 5),
                visible_fraction: round(a.visible_fraction, 4),
                n_points: a.n_points,
                mass_kg: round(a.mass_kg, 5),
            };
            h.apples += 1;
            h.mass_kg += truth.mass_kg;
            if truth.visible_fraction >= 0.25 {
                h.apples_visible25 += 1;
                h.mass_visible25_kg += truth.mass_kg;
            }
            if truth.n_points > 0 {
                with_points += 1;
            }
            self.apples.push(truth);
        }
        h.mass_kg = round(h.mass_kg, 4);
        h.mass_visible25_kg = round(h.mass_visible25_kg, 4);
        (h, with_points)
    }

    /// The tile's block: its rectangle in world coordinates (mm rounding) and attributes.
    fn block_polygon(&self, t: &TileResult, id: &str, cultivar: &str) -> Block {
        let sc = &self.scene;
        let p = &sc.p;
        let s = &t.spec;
        let corners = [
            (s.block_u[0], s.v_row - s.block_half_width),
            (s.block_u[1], s.v_row - s.block_half_width),
            (s.block_u[1], s.v_row + s.block_half_width),
            (s.block_u[0], s.v_row + s.block_half_width),
            (s.block_u[0], s.v_row - s.block_half_width),
        ];
        let ring: Vec<(f64, f64)> = corners
            .iter()
            .map(|&(u, v)| {
                let (e, n) = sc.to_world(u, v);
                (round(e, 3), round(n, 3))
            })
            .collect();
        let mut attributes = BTreeMap::new();
        attributes.insert("block_id".to_string(), id.to_string());
        attributes.insert("row".to_string(), (s.row + 1).to_string());
        attributes.insert("cultivar".to_string(), cultivar.to_string());
        attributes.insert("trees".to_string(), p.trees_per_block.to_string());
        Block {
            id: id.to_string(),
            row: Some((s.row + 1).to_string()),
            cultivar: Some(cultivar.to_string()),
            geometry: geo::MultiPolygon(vec![geo::Polygon::new(
                geo::LineString::from(ring),
                vec![],
            )]),
            attributes,
        }
    }

    fn finish(self) -> (BlockSet, Vec<TruthApple>, Vec<HarvestRow>, Meta) {
        let p = self.scene.p.clone();
        let meta = Meta {
            generator: format!("orchard synth {}", env!("CARGO_PKG_VERSION")),
            seed: p.seed,
            params: p,
            crs: format!("EPSG:{EPSG}"),
            points: self.points,
            counts: self.counts,
            labels_format:
                "labels.bin: one little-endian u32 per point in cloud order; 0 ground, 1 wood, \
                2 leaf, 3 plate, 4 tag, 5 red_leaf, 6 fallen_apple, 7 crabapple, 8 outlier, \
                1000 + apple_id = apple; bit 31 set = superimposed shifted copy"
                    .to_string(),
            blocks: self.block_meta,
        };
        let blocks = BlockSet {
            path: PathBuf::new(),
            blocks: self.blocks,
            crs: Some(Crs::from_epsg(EPSG)),
        };
        (blocks, self.apples, self.harvest, meta)
    }
}

/// Reorders a tile's points along a Morton (Z-order) curve of 2 cm cells in the local frame:
/// neighbouring points become neighbours in the file, which makes LAZ about half the size
/// (the generator emits points by kind, scattered over the tile). Labels move with the points.
fn spatial_order(
    chunk: PointChunk,
    labels: Vec<u32>,
    local: &super::tile::TilePoints,
) -> (PointChunk, Vec<u32>) {
    fn spread(v: u64) -> u64 {
        // interleave the low 21 bits with two zero bits each
        let mut x = v & 0x1f_ffff;
        x = (x | x << 32) & 0x1f_0000_0000_ffff;
        x = (x | x << 16) & 0x1f_0000_ff00_00ff;
        x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
        x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
        x = (x | x << 2) & 0x1249_2492_4924_9249;
        x
    }
    let n = labels.len();
    if n == 0 {
        return (chunk, labels);
    }
    let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    let (u0, v0, z0) = (min(&local.u), min(&local.v), min(&local.z));
    let key = |i: usize| {
        let q = |x: f64, o: f64| (((x - o) / 0.02).max(0.0) as u64).min(0x1f_ffff);
        spread(q(local.u[i], u0)) | spread(q(local.v[i], v0)) << 1 | spread(q(local.z[i], z0)) << 2
    };
    let mut order: Vec<(u64, u32)> = (0..n).map(|i| (key(i), i as u32)).collect();
    order.sort_unstable();
    let pick = |col: &[f64]| {
        order
            .iter()
            .map(|&(_, i)| col[i as usize])
            .collect::<Vec<f64>>()
    };
    let out = PointChunk {
        x: pick(&chunk.x),
        y: pick(&chunk.y),
        z: pick(&chunk.z),
        rgb: order.iter().map(|&(_, i)| chunk.rgb[i as usize]).collect(),
    };
    let lab = order.iter().map(|&(_, i)| labels[i as usize]).collect();
    (out, lab)
}

fn round(v: f64, digits: i32) -> f64 {
    let f = 10f64.powi(digits);
    (v * f).round() / f
}

/// Generates the tiles in parallel batches and hands them to `sink` in tile order.
fn for_each_tile(p: &SynthParams, mut sink: impl FnMut(&TileResult) -> Result<()>) -> Result<()> {
    let scene = Scene::new(p);
    let tiles = scene.tiles();
    let batch = (rayon::current_num_threads() * 2).max(2);
    for group in tiles.chunks(batch) {
        let results: Vec<TileResult> = group.par_iter().map(|t| generate_tile(&scene, t)).collect();
        for r in &results {
            sink(r)?;
        }
    }
    Ok(())
}

/// Generates a whole orchard in memory.
pub fn generate(p: &SynthParams) -> Result<Orchard> {
    p.check()?;
    let mut asm = Assembler::new(p);
    let mut cloud = PointChunk::default();
    let mut all_labels = Vec::new();
    for_each_tile(p, |t| {
        let (c, l) = asm.take(t);
        cloud.x.extend(c.x);
        cloud.y.extend(c.y);
        cloud.z.extend(c.z);
        cloud.rgb.extend(c.rgb);
        all_labels.extend(l);
        Ok(())
    })?;
    let (blocks, apples, harvest, meta) = asm.finish();
    Ok(Orchard {
        cloud,
        labels: all_labels,
        blocks,
        apples,
        harvest,
        meta,
    })
}

/// What [`write_orchard`] wrote.
#[derive(Debug, Clone)]
pub struct WriteSummary {
    /// Files written.
    pub files: Vec<PathBuf>,
    /// The summary also written as meta.json.
    pub meta: Meta,
    /// Number of truth apples.
    pub apples: usize,
}

/// Names of every file `write_orchard` writes for a cloud of `kind`.
pub fn output_names(kind: CloudFileKind) -> Vec<String> {
    let cloud = match kind {
        CloudFileKind::Las => "cloud.las",
        CloudFileKind::Laz => "cloud.laz",
        CloudFileKind::Ply => "cloud.ply",
    };
    [
        cloud,
        "labels.bin",
        "blocks.shp",
        "blocks.shx",
        "blocks.dbf",
        "blocks.prj",
        "blocks.geojson",
        "truth_apples.csv",
        "harvest.csv",
        "meta.json",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// Generates the orchard and streams it to `dir` (see the module docs for the files). Refuses
/// to overwrite any of them without `force`, before doing any work. `on_tile` is called after
/// every tile (for progress) with the number of tiles done; `preview` renders a side view of
/// tile `preview.1` to the PNG `preview.0`.
pub fn write_orchard(
    p: &SynthParams,
    dir: &Path,
    kind: CloudFileKind,
    force: bool,
    preview: Option<(&Path, usize)>,
    mut on_tile: impl FnMut(usize),
) -> Result<WriteSummary> {
    p.check()?;
    let out = OutputDir::create(dir, force)?;
    let names = output_names(kind);
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    out.check(&refs)?;
    if let Some((png, _)) = preview {
        orchard_io::atomic::check_writable(png, force)?;
    }
    let opts = WriteOptions {
        crs: Some(Crs::from_epsg(EPSG)),
        offset: Some([
            (p.origin_e / 1000.0).floor() * 1000.0,
            (p.origin_n / 1000.0).floor() * 1000.0,
            0.0,
        ]),
        ..Default::default()
    };
    let mut writer = CloudWriter::create(&out.path(&names[0]), &opts, force)?;
    let mut lab_file = out.file("labels.bin")?;
    let lab_path = out.path("labels.bin");
    let mut lab_buf = std::io::BufWriter::with_capacity(
        1 << 20,
        lab_file
            .file()
            .try_clone()
            .map_err(|e| Error::io(&lab_path, e))?,
    );
    let mut asm = Assembler::new(p);
    let mut done = 0;
    let mut preview_err = None;
    for_each_tile(p, |t| {
        if let Some((png, idx)) = preview {
            if t.spec.index == idx {
                if let Err(e) = super::preview::side_view(&asm.scene, t, png, force) {
                    preview_err = Some(e);
                }
            }
        }
        let (chunk, labels) = asm.take(t);
        writer.write_chunk(&chunk)?;
        lab_buf
            .write_all(&labels::to_bytes(&labels))
            .map_err(|e| Error::io(&lab_path, e))?;
        done += 1;
        on_tile(done);
        Ok(())
    })?;
    if let Some(e) = preview_err {
        return Err(e);
    }
    lab_buf.flush().map_err(|e| Error::io(&lab_path, e))?;
    drop(lab_buf);
    writer.finish()?;
    lab_file.commit()?;
    let (blocks, apples, harvest, meta) = asm.finish();
    write_blocks_shapefile(&out.path("blocks.shp"), &blocks, &[], force)?;
    write_blocks_geojson(&out.path("blocks.geojson"), &blocks, &[], force)?;
    write_csv(&out.path("truth_apples.csv"), &apples, force)?;
    write_csv(&out.path("harvest.csv"), &harvest, force)?;
    let mut json =
        serde_json::to_vec_pretty(&meta).map_err(|e| Error::Numeric(format!("meta.json: {e}")))?;
    json.push(b'\n');
    orchard_io::atomic::write_bytes(out.path("meta.json"), &json, force)?;
    let n_apples = apples.len();
    Ok(WriteSummary {
        files: names.iter().map(|n| out.path(n)).collect(),
        meta,
        apples: n_apples,
    })
}

fn write_csv<T: Serialize>(path: &Path, rows: &[T], force: bool) -> Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r)
            .map_err(|e| Error::bad_input(path, e.to_string()))?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| Error::bad_input(path, e.to_string()))?;
    let mut f = AtomicFile::create(path, force)?;
    f.file().write_all(&bytes).map_err(|e| Error::io(path, e))?;
    f.commit()
}
