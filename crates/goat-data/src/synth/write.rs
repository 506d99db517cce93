//! Writing scenes in goat-synth's layouts: each file's bytes from what the layout table says it
//! holds ([`Content`]), the per-scene journal that lets a rerun resume, and the run summary.

use crate::srgb::{from_linear, to_linear};
use std::cell::OnceCell;
use std::path::{Path, PathBuf};

use ::image::{DynamicImage, RgbImage};
use rayon::prelude::*;
use serde::Serialize;

use super::layout::{Content, Encoding, Side};
use super::{
    sparsify_like_lidar, Layout, Rendered, Scene, SynthConfig, DYNAMIC_REPLICA_BASELINE_M, FAT_FX,
    MIDDLEBURY_2005_SCALE, STEREOCARLA_BASELINE_CM, VKITTI2_FX,
};
use crate::batch::{Progress, WorkerShare};
use crate::disparity::DisparityMap;
use crate::error::{Error, Problem, Result};
use crate::formats::{
    self, depth, falling_things, hdf5, kitti, middlebury, npy, pfm, png16, rgb_disparity, scaled,
    DisparityFormat, WriteOptions,
};
use crate::journal::{Claims, Family, Journal};
use crate::labels::{Label, LabelMap};
use crate::paths::OutDir;
use crate::rng::derive_seed;

/// Per-scene numbers recorded in the run summary.
#[derive(Debug, Clone, Serialize)]
pub struct SceneSummary {
    /// Scene index.
    pub index: u64,
    /// Number of objects.
    pub objects: usize,
    /// Smallest and largest left disparity.
    pub disparity_range: [f32; 2],
    /// Fraction of left pixels occluded by a nearer surface.
    pub occluded_left: f64,
    /// Fraction of left pixels whose match is outside the right image.
    pub out_of_view_left: f64,
    /// Whether the files already existed and were kept (not in the written summary, which is the
    /// same whether a run was resumed or not).
    #[serde(skip)]
    pub skipped: bool,
}

/// The outcome of [`write_dataset`].
#[derive(Debug, Clone, Serialize)]
pub struct SynthReport {
    /// The configuration used.
    pub config: SynthConfig,
    /// Layouts written.
    pub layouts: Vec<Layout>,
    /// Scenes written or kept, in index order.
    pub scenes: Vec<SceneSummary>,
    /// Scenes that failed, with the reason.
    pub failures: Vec<(u64, String)>,
}

impl SynthReport {
    /// The summary `goat-synth` prints for a dataset written to `out`: counts, size, layouts,
    /// the mean occluded fraction.
    pub fn render_text(&self, out: &Path) -> String {
        let kept = self.scenes.iter().filter(|s| s.skipped).count();
        let occ: f64 = self.scenes.iter().map(|s| s.occluded_left).sum::<f64>()
            / self.scenes.len().max(1) as f64;
        let layouts: Vec<String> = self.layouts.iter().map(|l| l.name().to_string()).collect();
        format!(
            "goat-synth: {} scenes ({} written, {} already complete, {} failed) of {}x{} in {} -> {}\n\
             goat-synth: mean occluded fraction (left view) {:.2}%\n",
            self.scenes.len() + self.failures.len(),
            self.scenes.len() - kept,
            kept,
            self.failures.len(),
            self.config.width,
            self.config.height,
            layouts.join(", "),
            out.display(),
            100.0 * occ
        )
    }
}

impl crate::batch::BatchReport for SynthReport {
    fn errors(&self) -> Vec<String> {
        let line = |(i, e): &(u64, String)| format!("scene {i}: {e}");
        self.failures.iter().map(line).collect()
    }
}

impl SceneSummary {
    /// The numbers of scene `index`, rendered as `r`.
    fn of(index: u64, scene: &Scene, r: &Rendered, skipped: bool) -> SceneSummary {
        let n = (scene.width * scene.height) as f64;
        let d = r.disp_left.data();
        SceneSummary {
            index,
            objects: scene.surfaces.len() - 1,
            disparity_range: [
                d.iter().cloned().fold(f32::INFINITY, f32::min),
                d.iter().cloned().fold(f32::NEG_INFINITY, f32::max),
            ],
            occluded_left: r.labels_left.count(Label::Occluded) as f64 / n,
            out_of_view_left: r.labels_left.count(Label::OutOfView) as f64 / n,
            skipped,
        }
    }
}

fn png(img: DynamicImage) -> Result<Vec<u8>> {
    formats::image::encode(&img, formats::image::ImageEncoding::Png)
}

fn rgb_png(img: &RgbImage) -> Result<Vec<u8>> {
    png(DynamicImage::ImageRgb8(img.clone()))
}

/// `img` as a JPEG (the repository's image writer, quality 95).
fn jpeg(img: &RgbImage) -> Result<Vec<u8>> {
    formats::image::encode(
        &DynamicImage::ImageRgb8(img.clone()),
        formats::image::ImageEncoding::Jpeg,
    )
}

/// An 8-bit grey PNG of `width` x `height`: 255 at the pixels (row-major indices) where `set`
/// holds, 0 elsewhere.
fn mask_png(width: usize, height: usize, set: impl Fn(usize) -> bool) -> Result<Vec<u8>> {
    let levels = (0..width * height)
        .map(|i| if set(i) { 255 } else { 0 })
        .collect();
    let img =
        ::image::GrayImage::from_raw(width as u32, height as u32, levels).expect("dimensions");
    png(DynamicImage::ImageLuma8(img))
}

/// The `intrinsic.txt` of the `vkitti2` layout, in the real file's format (`frame cameraID
/// K[0,0] K[1,1] K[0,2] K[1,2]`): frame 0 of both cameras at [`VKITTI2_FX`], the principal
/// point at the centre of the pixel grid (`(W − 1) / 2`, as the release's 620.5 for 1242 px).
fn vkitti2_intrinsics(cfg: &SynthConfig) -> String {
    let cx = (cfg.width as f64 - 1.0) / 2.0;
    let cy = (cfg.height as f64 - 1.0) / 2.0;
    let mut text = String::from("frame cameraID K[0,0] K[1,1] K[0,2] K[1,2]\n");
    for camera in 0..2 {
        text.push_str(&format!("0 {camera} {VKITTI2_FX} {VKITTI2_FX} {cx} {cy}\n"));
    }
    text
}

/// `map` with every pixel that is not [`Label::Visible`] in `labels` invalid (KITTI's
/// `disp_noc`: ground truth of pixels seen by both cameras only).
fn visible_only(map: &DisparityMap, labels: &LabelMap) -> DisparityMap {
    let mut noc = map.clone();
    for y in 0..map.height() {
        for x in 0..map.width() {
            if labels.get(x, y) != Label::Visible {
                noc.set(x, y, DisparityMap::INVALID);
            }
        }
    }
    noc
}

/// The `calib.txt` of a scene (Middlebury 2014 / MiddEval3 / ETH3D keys): both cameras with
/// focal length 1000 px and the principal point at the centre, no offset, a 100 mm baseline,
/// `ndisp` the maximum disparity rounded up to a multiple of 16, `vmin`/`vmax` the left view's
/// range.
/// The `dynamicreplica` layout's `frame_annotations_train.jgz` of scene `i`: its one frame pair
/// as Dynamic Replica's annotations list them (Implicitron `FrameAnnotation`s with a
/// `camera_name`; paths relative to the split), PyTorch3D cameras with identity rotation, the
/// right one [`DYNAMIC_REPLICA_BASELINE_M`] along x, NDC focal length (`ndc_isotropic`) of
/// fx = the image width. Gzipped with no name and time stamp 0: the same bytes every time.
fn dynamic_replica_annotations(cfg: &SynthConfig, i: u64) -> Result<Vec<u8>> {
    use std::io::Write;
    let (w, h) = (cfg.width as f64, cfg.height as f64);
    let focal = w / (w.min(h) / 2.0);
    let seq = format!("synth{i:04}");
    let frames: Vec<serde_json::Value> = [("left", 0.0), ("right", DYNAMIC_REPLICA_BASELINE_M)]
        .into_iter()
        .map(|(cam, tx)| {
            serde_json::json!({
                "sequence_name": seq,
                "frame_number": 0,
                "frame_timestamp": 0.0,
                "camera_name": cam,
                "image": {"path": format!("{seq}/images/{seq}_{cam}-0000.png"),
                          "size": [cfg.height, cfg.width]},
                "depth": {"path": format!("{seq}/depths/{seq}_{cam}-0000.geometric.png"),
                          "scale_adjustment": 1.0, "mask_path": null},
                "mask": {"path": format!("{seq}/masks/{seq}_{cam}-0000.png"),
                         "mass": cfg.width * cfg.height},
                "viewpoint": {"R": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                              "T": [tx, 0.0, 0.0], "focal_length": [focal, focal],
                              "principal_point": [0.0, 0.0],
                              "intrinsics_format": "ndc_isotropic"},
                "meta": {},
            })
        })
        .collect();
    let json = serde_json::to_string(&frames).expect("serialisable");
    let mut gz = flate2::GzBuilder::new()
        .mtime(0)
        .write(Vec::new(), flate2::Compression::default());
    let err = |e: std::io::Error| crate::Error::encode("synth", format!("gzip: {e}"));
    gz.write_all(json.as_bytes()).map_err(err)?;
    gz.finish().map_err(err)
}

fn calib_txt(cfg: &SynthConfig, summary: &SceneSummary) -> String {
    let focal = 1000.0;
    let cx = cfg.width as f64 / 2.0;
    let cy = cfg.height as f64 / 2.0;
    let calib = middlebury::Calib {
        cam0: [focal, 0.0, cx, 0.0, focal, cy, 0.0, 0.0, 1.0],
        cam1: [focal, 0.0, cx, 0.0, focal, cy, 0.0, 0.0, 1.0],
        doffs: 0.0,
        baseline: 100.0,
        width: cfg.width as u32,
        height: cfg.height as u32,
        ndisp: (cfg.max_disparity.ceil() as u32).div_ceil(16) * 16,
        isint: Some(0),
        vmin: Some(f64::from(summary.disparity_range[0].floor())),
        vmax: Some(f64::from(summary.disparity_range[1].ceil())),
        dyavg: Some(0.0),
        dymax: Some(0.0),
    };
    middlebury::format_calib(&calib)
}

/// `img` under other light: each channel's linear intensity times `gain[channel]`, clipped
/// (a 256-entry table per channel, so the result depends on the input bytes only). The
/// geometry is unchanged, so the disparities of the original view still hold.
fn relit(img: &RgbImage, gain: [f64; 3]) -> RgbImage {
    let table: Vec<[u8; 256]> = gain
        .iter()
        .map(|&g| {
            let mut t = [0u8; 256];
            for (v, out) in t.iter_mut().enumerate() {
                let lin = (to_linear(v as f64 / 255.0) * g).clamp(0.0, 1.0);
                *out = (from_linear(lin) * 255.0).round() as u8;
            }
            t
        })
        .collect();
    let mut out = img.clone();
    for px in out.pixels_mut() {
        for (k, c) in px.0.iter_mut().enumerate() {
            *c = table[k][usize::from(*c)];
        }
    }
    out
}

/// `map` with every disparity an 8-bit map at `scale` cannot hold (`round(d·scale) > 255`)
/// made unknown, as the real 2005/2006 maps leave what they cannot store at 0.
fn fit_8bit(map: &DisparityMap, scale: f32) -> DisparityMap {
    let data = map
        .data()
        .iter()
        .map(|&d| {
            if (d * scale).round() > 255.0 {
                DisparityMap::INVALID
            } else {
                d
            }
        })
        .collect();
    DisparityMap::new(map.width(), map.height(), data).expect("same dimensions")
}

/// A Falling Things depth PNG of `map` at [`FAT_FX`]: `round(fx · 0.06 m / d · 10⁴)` in 0.1 mm
/// units. Depth beyond the 16 bits' 6.5535 m (disparity below about 7.03 px at this fx) is
/// stored as 0, no depth, which the readers take as no ground truth.
fn fat_depth(map: &DisparityMap) -> Result<Vec<u8>> {
    let k = FAT_FX * falling_things::BASELINE_M * falling_things::UNITS_PER_M;
    let data = map
        .data()
        .iter()
        .map(|&d| {
            if (k / f64::from(d)).round() > 65535.0 {
                DisparityMap::INVALID
            } else {
                d
            }
        })
        .collect();
    let fitted = DisparityMap::new(map.width(), map.height(), data).expect("same dimensions");
    falling_things::encode(&fitted, FAT_FX)
}

/// `_camera_settings.json` of the real Falling Things release (field names and order), for a
/// pair of cameras of this size at [`FAT_FX`].
#[derive(Serialize)]
struct FatSettings {
    camera_settings: [FatCamera; 2],
}

#[derive(Serialize)]
struct FatCamera {
    name: &'static str,
    horizontal_fov: f64,
    intrinsic_settings: FatIntrinsics,
    captured_image_size: FatSize,
}

#[derive(Serialize)]
#[allow(non_snake_case)]
struct FatIntrinsics {
    resX: usize,
    resY: usize,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    s: f64,
}

#[derive(Serialize)]
struct FatSize {
    width: usize,
    height: usize,
}

/// The `_camera_settings.json` of the `fallingthings` layout: left and right cameras with
/// fx = fy = [`FAT_FX`], the principal point at the centre, the field of view that fx gives
/// (64° at the real 960 px), as `formats::falling_things::parse_camera_fx` reads it.
fn fat_camera_settings(cfg: &SynthConfig) -> String {
    let (w, h) = (cfg.width, cfg.height);
    let camera = |name| FatCamera {
        name,
        // Rounded to 1/100 degree: a readable number that is still the same on every platform.
        horizontal_fov: ((2.0 * (w as f64 / (2.0 * FAT_FX)).atan()).to_degrees() * 100.0).round()
            / 100.0,
        intrinsic_settings: FatIntrinsics {
            resX: w,
            resY: h,
            fx: FAT_FX,
            fy: FAT_FX,
            cx: w as f64 / 2.0,
            cy: h as f64 / 2.0,
            s: 0.0,
        },
        captured_image_size: FatSize {
            width: w,
            height: h,
        },
    };
    let settings = FatSettings {
        camera_settings: [camera("Left"), camera("Right")],
    };
    let mut json = serde_json::to_string_pretty(&settings).expect("serialisable");
    json.push('\n');
    json
}

/// The `_object_settings.json` of the `fallingthings` layout: the real file's two lists, empty
/// (the synthetic objects are planes, not YCB models).
const FAT_OBJECT_SETTINGS: &str =
    "{\n  \"exported_object_classes\": [],\n  \"exported_objects\": []\n}\n";

/// One scene's render and what its files derive from it: each derived map is made once per
/// scene, however many layouts write it.
struct SceneData<'a> {
    cfg: &'a SynthConfig,
    index: u64,
    r: &'a Rendered,
    summary: &'a SceneSummary,
    /// The LiDAR-like subset of the left truth, shared by every layout with sparse ground truth.
    lidar: OnceCell<DisparityMap>,
    /// `lidar` where the left pixel's match is visible.
    lidar_visible: OnceCell<DisparityMap>,
}

impl SceneData<'_> {
    fn view(&self, side: Side) -> &RgbImage {
        match side {
            Side::Left => &self.r.left,
            Side::Right => &self.r.right,
        }
    }

    fn disp(&self, side: Side) -> &DisparityMap {
        match side {
            Side::Left => &self.r.disp_left,
            Side::Right => &self.r.disp_right,
        }
    }

    fn labels(&self, side: Side) -> &LabelMap {
        match side {
            Side::Left => &self.r.labels_left,
            Side::Right => &self.r.labels_right,
        }
    }

    fn lidar(&self) -> &DisparityMap {
        self.lidar.get_or_init(|| {
            let seed = derive_seed(self.cfg.seed, &format!("lidar/{}", self.index));
            sparsify_like_lidar(&self.r.disp_left, seed)
        })
    }

    fn lidar_visible(&self) -> &DisparityMap {
        self.lidar_visible
            .get_or_init(|| visible_only(self.lidar(), &self.r.labels_left))
    }

    /// The bytes of a file holding `what`.
    fn encode(&self, what: Content) -> Result<Vec<u8>> {
        let (w, h) = (self.cfg.width, self.cfg.height);
        Ok(match what {
            Content::Png(side) => rgb_png(self.view(side))?,
            Content::Jpeg(side) => jpeg(self.view(side))?,
            Content::Relit(side, gain) => rgb_png(&relit(self.view(side), gain))?,
            Content::Disp(side, Encoding::F16Depth) => {
                depth::encode_png_f16(self.disp(side), w as f64 * DYNAMIC_REPLICA_BASELINE_M)?
            }
            Content::Disp(side, encoding) => encode_disparity(self.disp(side), encoding)?,
            Content::Lidar(encoding) => encode_disparity(self.lidar(), encoding)?,
            Content::LidarVisible(encoding) => encode_disparity(self.lidar_visible(), encoding)?,
            Content::Labels(side) => {
                let levels = self.labels(side).label_levels();
                let img =
                    ::image::GrayImage::from_raw(w as u32, h as u32, levels).expect("dimensions");
                png(DynamicImage::ImageLuma8(img))?
            }
            Content::Nocc(side) => middlebury::encode_mask(self.labels(side))?,
            Content::LeftLabelMask(label) => {
                let labels = self.r.labels_left.data();
                mask_png(w, h, |k| labels[k] == label)?
            }
            Content::ValidMask(side) => {
                let d = self.disp(side).data();
                mask_png(w, h, |k| d[k].is_finite())?
            }
            Content::LeftValidMask => {
                let d = self.r.disp_left.data();
                mask_png(w, h, |k| d[k].is_finite())?
            }
            Content::Calib => calib_txt(self.cfg, self.summary).into_bytes(),
            Content::Dmin => b"0\n".to_vec(),
            Content::FatCameras => fat_camera_settings(self.cfg).into_bytes(),
            Content::FatObjects => FAT_OBJECT_SETTINGS.as_bytes().to_vec(),
            Content::Vkitti2Intrinsics => vkitti2_intrinsics(self.cfg).into_bytes(),
            Content::DynamicReplicaAnnotations => {
                dynamic_replica_annotations(self.cfg, self.index)?
            }
        })
    }
}

/// `map` stored as `encoding` stores it.
fn encode_disparity(map: &DisparityMap, encoding: Encoding) -> Result<Vec<u8>> {
    let scale = MIDDLEBURY_2005_SCALE;
    match encoding {
        Encoding::Pfm => pfm::encode_disparity(map),
        Encoding::KittiPng => kitti::encode(map, kitti::Overflow::Error),
        Encoding::Scaled8 => scaled::encode_png(&fit_8bit(map, scale), scale),
        Encoding::FatDepth => fat_depth(map),
        Encoding::SintelRgb => rgb_disparity::encode(map, rgb_disparity::Packing::Sintel),
        Encoding::FsdRgb => rgb_disparity::encode(map, rgb_disparity::Packing::Fsd),
        Encoding::Png16(divisor) => png16::encode(map, divisor, png16::Overflow::Error),
        Encoding::TartanAirDepth => depth::encode_npy(map, depth::TARTANAIR_BF),
        Encoding::TartanAir2Depth => depth::encode_png_f32(map, depth::TARTANAIR_BF),
        Encoding::Vkitti2Depth => depth::encode_vkitti2(map, VKITTI2_FX),
        Encoding::Dsp5 => hdf5::encode_disparity(&hdf5::upsample2(map)),
        Encoding::NpyZeroInvalid => formats::encode_disparity(
            map,
            DisparityFormat::NpyZeroInvalid,
            &WriteOptions::default(),
        ),
        Encoding::Npy => npy::encode_disparity(map),
        Encoding::ExrG => formats::exr::encode_channel(map, "G"),
        Encoding::Rgb24Depth => {
            depth::encode_rgb24(map, depth::SYNTHIA_SF_FX * depth::SYNTHIA_SF_BASELINE_M)
        }
        Encoding::F16Depth => unreachable!("encoded with the layout's camera in SceneData::encode"),
        Encoding::CmDepth => depth::encode_png_cm(
            map,
            depth::STEREOCARLA_FX * f64::from(STEREOCARLA_BASELINE_CM) / depth::CM_PER_M,
        ),
    }
}

/// Writes scene `i` in every requested layout under `out`.
///
/// A scene is kept (not rewritten) only when the journal of this configuration lists it with
/// every file still there at its recorded size: files from a run with another size, seed or
/// layout set are rewritten, never mistaken for finished.
fn write_scene(
    out: &OutDir,
    cfg: &SynthConfig,
    i: u64,
    layouts: &[Layout],
    (journal, claims): (&Journal, &Claims),
) -> Result<SceneSummary> {
    let scene = Scene::random(cfg, i);
    let files: Vec<PathBuf> = layouts.iter().flat_map(|l| l.files(i)).collect();
    let key = i.to_string();
    let print = crate::io::content_hash(&serde_json::to_string(&files).expect("serialisable"));
    let skipped = journal.finished(out, &key, &print).is_some();
    let r = scene.render();
    let summary = SceneSummary::of(i, &scene, &r, skipped);
    if skipped {
        return Ok(summary);
    }
    let data = SceneData {
        cfg,
        index: i,
        r: &r,
        summary: &summary,
        lidar: OnceCell::new(),
        lidar_visible: OnceCell::new(),
    };
    let new = check_ours(out, claims, &files)?;
    claims.claim(&new)?;
    let written = (|| {
        for layout in layouts {
            for (path, what) in layout.plan(i) {
                out.write(&path, &data.encode(what)?)?;
            }
        }
        Ok(())
    })();
    if let Err(e) = written {
        // Claims of files never created go, so a file the user puts there later is not taken
        // for goat-synth's.
        claims.release_uncreated(out, new)?;
        return Err(e);
    }
    journal.record(out, (&key, &print), &files, serde_json::Value::Null);
    Ok(summary)
}

/// Whether `path` holds a goat-synth summary (a JSON object with its `config`, `layouts` and
/// `scenes`), as every goat-synth run wrote one.
fn is_synth_summary(path: &Path) -> bool {
    // A real summary is a few MB at most; anything else is not one (and not read whole).
    let small = std::fs::symlink_metadata(path).is_ok_and(|m| m.is_file() && m.len() < 1 << 28);
    let Some(bytes) = small.then(|| std::fs::read(path).ok()).flatten() else {
        return false;
    };
    serde_json::from_slice::<serde_json::Value>(&bytes).is_ok_and(|v| {
        ["config", "layouts", "scenes"]
            .iter()
            .all(|k| v.get(k).is_some())
    })
}

/// The files of `files` not there yet (to be claimed); an existing one that no claim or journal
/// of goat-synth in this output names is a file the user put there: refused, naming it
/// (`docs/safety.md`: a tool never writes over a file it did not make).
fn check_ours(out: &OutDir, claims: &Claims, files: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut new = Vec::new();
    for f in files {
        let abs = out.join(f)?;
        if std::fs::symlink_metadata(&abs).is_ok() {
            if !claims.owns(f) {
                return Err(Error::config(
                    "synth",
                    "exists and was not written by goat-synth into this output (no claim or \
                     journal record names it): it is left as it is and the scene is skipped \
                     (move it away, or choose another --out)",
                )
                .with_problem(Problem::NotOurs)
                .at(&abs));
            }
        } else {
            new.push(f.clone());
        }
    }
    Ok(new)
}

/// Writes scenes `0..count` (this worker's share of them) in the given layouts under `out`, in
/// parallel. Scenes whose files all exist are kept unless `overwrite` (reruns resume). A failed
/// scene is recorded and the others go on. The summary is written last, to `goat-synth.json`
/// (or `goat-synth.{I}-of-{N}.json` for a worker share).
pub fn write_dataset(
    out: &Path,
    cfg: &SynthConfig,
    count: u64,
    layouts: &[Layout],
    share: WorkerShare,
    overwrite: bool,
    progress: &dyn Progress,
) -> Result<SynthReport> {
    cfg.validate()?;
    // What a scene costs in memory until the summary is written: its index, its outcome, its
    // line of the summary, and each of its files in the journal's and the claims' maps (a
    // name and a map entry, ~96 bytes, in each). Checked before anything is created.
    let files: Vec<PathBuf> = layouts.iter().flat_map(|l| l.files(0)).collect();
    let names: usize = files.iter().map(|f| f.as_os_str().len() + 96).sum();
    let per_scene = std::mem::size_of::<u64>()
        + std::mem::size_of::<(u64, Result<SceneSummary>)>()
        + std::mem::size_of::<SceneSummary>()
        + 2 * names;
    let mine = count / share.workers + u64::from(count % share.workers > share.worker);
    crate::Limits::default()
        .check_flag(
            "synth",
            "--count",
            mine,
            (
                "scenes in memory (summary, journal and claims)",
                0,
                per_scene as u64,
            ),
        )
        .map_err(|e| e.at(out))?;
    let name = if share.workers == 1 {
        "goat-synth.json".to_string()
    } else {
        format!("goat-synth.{}-of-{}.json", share.worker, share.workers)
    };
    // A summary is written whole (temporary name, rename), so an existing file under its name
    // that is not one is the user's: refused before anything is created.
    let summary = out.join(&name);
    if std::fs::symlink_metadata(&summary).is_ok() && !is_synth_summary(&summary) {
        return Err(Error::config(
            "synth",
            "exists and is not a goat-synth summary: nothing was written (move it away, or \
             choose another --out)",
        )
        .with_problem(Problem::NotOurs)
        .at(&summary));
    }
    // The lock of this share; temporary files of its dead predecessors are removed.
    let out = &OutDir::open(out, "goat-synth", share)?;
    let params =
        serde_json::to_string(&(env!("CARGO_PKG_VERSION"), cfg, layouts)).expect("serialisable");
    let journal = Journal::open(
        out,
        ".goat-synth",
        "scenes",
        &crate::io::content_hash(&params),
        share,
        overwrite,
    )?;
    let family = Family {
        claims: "goat-synth",
        journals: "scenes-",
    };
    let claims = Claims::open(out, ".goat-synth", (family, "goat-synth"), share)?;
    let indices: Vec<u64> = (0..count).filter(|&i| share.includes(i)).collect();
    progress.start(indices.len() as u64);
    let results: Vec<(u64, Result<SceneSummary>)> = indices
        .par_iter()
        .map(|&i| {
            let r = write_scene(out, cfg, i, layouts, (&journal, &claims));
            progress.inc(1);
            (i, r)
        })
        .collect();
    progress.finish();
    let mut report = SynthReport {
        config: cfg.clone(),
        layouts: layouts.to_vec(),
        scenes: Vec::new(),
        failures: Vec::new(),
    };
    for (i, r) in results {
        match r {
            Ok(s) => report.scenes.push(s),
            Err(e) => report.failures.push((i, e.to_string())),
        }
    }
    let json = serde_json::to_vec_pretty(&report).expect("serialisable");
    out.write(Path::new(&name), &json)?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::super::EXPOSURE_GAIN;
    use super::*;

    #[test]
    fn relighting_and_8bit_fitting_are_what_their_layouts_promise() {
        let mut img = RgbImage::new(2, 1);
        img.put_pixel(0, 0, ::image::Rgb([0, 128, 250]));
        img.put_pixel(1, 0, ::image::Rgb([255, 255, 255]));
        let e = relit(&img, EXPOSURE_GAIN);
        assert_eq!(e.get_pixel(0, 0).0[0], 0, "black stays black");
        assert!(e.get_pixel(0, 0).0[1] > 128);
        assert_eq!(e.get_pixel(1, 0).0, [255; 3], "white clips");
        assert_eq!(relit(&img, [1.0; 3]), img, "unit gain is the identity");
        let m = DisparityMap::new(3, 1, vec![127.0, 127.75, f32::INFINITY]).unwrap();
        let f = fit_8bit(&m, 2.0);
        assert_eq!(f.valid(0, 0), Some(127.0));
        assert_eq!(f.valid(1, 0), None, "round(255.5) does not fit 8 bits");
        // Depth beyond 6.5535 m (about 7.03 px at fx 768.16) is stored as no depth.
        let m = DisparityMap::new(2, 1, vec![7.0, 7.1]).unwrap();
        let d =
            falling_things::decode(&fat_depth(&m).unwrap(), FAT_FX, &Default::default()).unwrap();
        assert_eq!(d.valid(0, 0), None);
        assert!((d.get(1, 0) - 7.1).abs() < 1e-3);
    }

    #[test]
    fn upsampling_repeats_each_pixel_in_a_2x2_block() {
        let m =
            DisparityMap::new(3, 2, vec![1.0, 2.5, DisparityMap::INVALID, 4.0, 5.0, 6.0]).unwrap();
        let u = formats::hdf5::upsample2(&m);
        assert_eq!((u.width(), u.height()), (6, 4));
        for y in 0..4 {
            for x in 0..6 {
                assert_eq!(u.valid(x, y), m.valid(x / 2, y / 2), "({x},{y})");
            }
        }
    }

    #[test]
    fn vkitti2_intrinsics_read_back_with_the_layout_focal_length() {
        let text = vkitti2_intrinsics(&SynthConfig {
            width: 1242,
            height: 375,
            ..Default::default()
        });
        assert_eq!(
            text,
            "frame cameraID K[0,0] K[1,1] K[0,2] K[1,2]\n\
             0 0 725.0087 725.0087 620.5 187\n\
             0 1 725.0087 725.0087 620.5 187\n"
        );
        for camera in [0, 1] {
            assert_eq!(depth::parse_vkitti2_fx(&text, camera).unwrap(), VKITTI2_FX);
        }
    }
}
