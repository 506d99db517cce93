//! The layouts of the dataset families added after the first seven (`docs/dataset-families.md`
//! has each release's tree and encoding, with sources): one recogniser per family, each given a
//! file that can be a left image and returning its sample.
//!
//! | dataset | recognised by (left image) | right image | ground truth |
//! |---|---|---|---|
//! | MPI Sintel | `{clean,final}_left/SCENE/frame_NNNN.png` | `{clean,final}_right/` | `disparities/` (RGB), `occlusions/` (left view) |
//! | CREStereo | `NAME_left.jpg` | `NAME_right.jpg` | `NAME_{left,right}.disp.png` (v / 32) |
//! | InStereo2K | `NNNNNN/left.png` beside `left_disp.png` | `right.png` | `{left,right}_disp.png` (v / 100) |
//! | TartanAir | `image_left/NNNNNN_left.png` | `image_right/NNNNNN_right.png` | `depth_{left,right}/NNNNNN_{left,right}_depth.npy` (d = 80 / z) |
//! | TartanAir V2 | `image_lcam_front/NNNNNN_lcam_front.png` | `image_rcam_front/NNNNNN_rcam_front.png` | `depth_{l,r}cam_front/NNNNNN_{l,r}cam_front_depth.png` (float32 in RGBA, d = 80 / z) |
//! | Virtual KITTI 2 | `frames/rgb/Camera_0/rgb_NNNNN.jpg` | `Camera_1/` | `frames/depth/Camera_{0,1}/depth_NNNNN.png` (cm), fx from `intrinsic.txt` |
//! | Spring | `frame_left/frame_left_NNNN.png` | `frame_right/frame_right_NNNN.png` | `disp1_{left,right}/disp1_{left,right}_NNNN.dsp5` (HDF5, 2x) |
//! | DrivingStereo | `{train,test}-left-image/[left-image-{half,full}-size/]SEQ/NAME.{jpg,png}` | `-right-image/` | `-disparity-map/.../NAME.png` (v / 256 half size, v / 128 full size; left) |
//! | Booster | `camera_00/imN.png` | `camera_02/imN.png` | `disp_00.npy` (0 = none), `disp_02.npy` where shipped |
//! | UnrealStereo4K | `Image0/NNNNN.png` | `Image1/` | `Disp0/NNNNN.npy`, `Disp1/NNNNN.npy` |
//! | Argoverse | `stereo_front_left_rect/stereo_front_left_rect_T.jpg` | same position in sorted `stereo_front_right_rect/` | `disparity_maps_v1.1/.../stereo_front_left_rect_disparity/disparity_T.png` (v / 256) |
//! | FoundationStereo FSD | `left/rgb/NAME.jpg` | `right/rgb/NAME.jpg` | `left/disparity/NAME.png` (RGB packed) |
//! | Holopix50k | `left/NAME_left.jpg` | `right/NAME_right.jpg` | none (flip only) |
//! | IRS | `SCENE/l_N.png` beside `d_N.exr` | `r_N.png` | `d_N.exr` (float32 EXR, left view) |
//! | SYNTHIA-SF | `SEQk/RGBLeft/NNNNNNN.png` | `RGBRight/` | `Depth{Left,Right}/` (24-bit RGB depth, `B·f = 0.6 × 847.63`) |
//! | ApolloScape | `camera_5/T_Camera_5.jpg` | `camera_6/T_Camera_6.jpg` | `disparity/T_Camera_5.png` (v / 200, left view) |
//! | StereoCarla | the right camera's `baseline_BBB/rgb/NAME.png` beside `left/rgb/NAME.png` | itself | `left/depth/NAME.png` (cm, `d = B_cm/100 · 1385.64 / z`) |
//!
//! Middlebury 2021 (by its scene names) and SceneFlow's Monkaa (one directory between the pass
//! and `left/`) are named in `scan.rs`, whose layouts they share.

use std::path::{Path, PathBuf};

use super::{has_component, Scanner};
use crate::formats::depth;
use crate::manifest::{DispEncoding, Entry};
use crate::pairs::replace_component;

/// The cameras and encoding of a TartanAir release ([`Scanner::tartanair_pair`]).
struct TartanAirCams {
    dataset: &'static str,
    /// The left and right cameras' names (`left`/`right`, V2's `lcam_front`/`rcam_front`).
    cams: (&'static str, &'static str),
    splits: &'static [&'static str],
    /// The depth files' extension and encoding.
    depth: (&'static str, DispEncoding),
}

/// TartanAir: `ENV/{Easy,Hard}/PNNN/image_left/NNNNNN_left.png`.
const TARTANAIR: TartanAirCams = TartanAirCams {
    dataset: "tartanair",
    cams: ("left", "right"),
    splits: &["Easy", "Hard"],
    depth: ("npy", DispEncoding::DepthNpy),
};

/// TartanAir V2: `ENV/Data_{easy,hard}/PNNN/image_lcam_front/NNNNNN_lcam_front.png`. Only the
/// front cameras are taken as a pair: the two camera sets are side by side along the rig's x
/// axis, so for the cameras facing left or right the baseline runs along the view
/// (`docs/dataset-families.md`, TartanAir V2).
const TARTANAIR_V2: TartanAirCams = TartanAirCams {
    dataset: "tartanair2",
    cams: ("lcam_front", "rcam_front"),
    splits: &["Data_easy", "Data_hard"],
    depth: ("png", DispEncoding::DepthPngF32),
};

/// The name of `p`'s directory.
fn dir_name(p: &Path) -> &str {
    p.parent()
        .and_then(|d| d.file_name())
        .and_then(|n| n.to_str())
        .unwrap_or("")
}

/// `p` with its file name replaced.
fn with_name(p: &Path, name: &str) -> PathBuf {
    p.with_file_name(name)
}

/// The first component of `rel` that is one of `names`.
fn split_of(rel: &Path, names: &[&str]) -> Option<String> {
    rel.components()
        .filter_map(|c| c.as_os_str().to_str())
        .find(|c| names.contains(c))
        .map(str::to_string)
}

impl Scanner<'_> {
    /// The sample whose left image is `rel` in one of this module's layouts.
    pub(super) fn more(&self, rel: &Path, file: &str) -> Option<Entry> {
        let pdir = dir_name(rel);
        let grand = rel
            .parent()
            .and_then(Path::parent)
            .and_then(|p| p.file_name())
            .and_then(|n| n.to_str())
            .unwrap_or("");
        if (grand == "clean_left" || grand == "final_left") && file.ends_with(".png") {
            return self.sintel(rel, grand);
        }
        if pdir == "image_left" && file.ends_with("_left.png") {
            return self.tartanair_pair(rel, file, &TARTANAIR);
        }
        if pdir == "image_lcam_front" && file.ends_with("_lcam_front.png") {
            return self.tartanair_pair(rel, file, &TARTANAIR_V2);
        }
        if pdir == "Camera_0" && file.starts_with("rgb_") {
            return self.vkitti2(rel, file);
        }
        if pdir == "frame_left" && file.starts_with("frame_left_") {
            return self.spring(rel, file);
        }
        let ds_side = rel
            .components()
            .filter_map(|c| c.as_os_str().to_str())
            .find_map(|c| c.strip_suffix("-left-image"));
        if let Some(side) = ds_side {
            return self.drivingstereo(rel, side);
        }
        if pdir == "camera_00" && file.starts_with("im") && file.ends_with(".png") {
            return self.booster(rel);
        }
        if pdir == "Image0" && file.ends_with(".png") {
            return self.unrealstereo4k(rel);
        }
        if pdir == "stereo_front_left_rect" {
            return self.argoverse(rel, file);
        }
        if pdir == "rgb" && grand == "left" {
            if let Some(e) = self.fsd(rel) {
                return Some(e);
            }
        }
        if pdir == "rgb" {
            if let Some(cm) = grand.strip_prefix("baseline_") {
                return self.stereocarla(rel, cm);
            }
        }
        if pdir == "RGBLeft" && file.ends_with(".png") {
            return self.synthia_sf(rel);
        }
        if pdir == "camera_5" && file.ends_with("_Camera_5.jpg") {
            return self.apolloscape(rel, file);
        }
        if let Some(n) = file.strip_prefix("l_").and_then(|f| f.strip_suffix(".png")) {
            if let Some(e) = self.irs(rel, n) {
                return Some(e);
            }
        }
        if pdir == "left" && file.ends_with("_left.jpg") {
            if let Some(e) = self.holopix50k(rel, file) {
                return Some(e);
            }
        }
        if let Some(stem) = file.strip_suffix("_left.jpg") {
            return self.crestereo(rel, stem);
        }
        if file == "left.png" {
            return self.instereo2k(rel);
        }
        None
    }

    /// The names of the regular files in directory `dir` (relative), sorted; read once per
    /// directory and walk.
    fn sorted_files(&self, dir: &Path) -> std::cell::Ref<'_, Vec<String>> {
        if !self.dirs.borrow().contains_key(dir) {
            let mut names: Vec<String> = std::fs::read_dir(self.root.join(dir))
                .into_iter()
                .flatten()
                .flatten()
                .filter(|d| d.file_type().is_ok_and(|t| t.is_file()))
                .filter_map(|d| d.file_name().into_string().ok())
                .collect();
            names.sort();
            self.dirs.borrow_mut().insert(dir.to_path_buf(), names);
        }
        std::cell::Ref::map(self.dirs.borrow(), |m| &m[dir])
    }

    /// `fx` of camera 0 in a Virtual KITTI 2 `intrinsic.txt`, read once per file and at most
    /// its first 1 MiB (the release's files are about 100 KB).
    fn vkitti2_fx(&self, calib: &Path) -> Option<f64> {
        if let Some(fx) = self.fx.borrow().get(calib) {
            return *fx;
        }
        let read = || -> Option<f64> {
            use std::io::Read;
            if !self.exists(calib) {
                return None;
            }
            let mut t = String::new();
            std::fs::File::open(self.root.join(calib))
                .ok()?
                .take(1 << 20)
                .read_to_string(&mut t)
                .ok()?;
            depth::parse_vkitti2_fx(&t, 0).ok()
        };
        let fx = read();
        self.fx.borrow_mut().insert(calib.to_path_buf(), fx);
        fx
    }

    fn pair(&self, rel: &Path, right: PathBuf, dataset: &str) -> Option<Entry> {
        self.exists(&right)
            .then(|| self.sample(rel, right, dataset, None))
    }

    /// [`Scanner::pair`] for the layouts that name both the directory and the file after the
    /// side: the right image is `right_file` in the directory `rel` has with its `dirs.0`
    /// component renamed `dirs.1`.
    fn twin(&self, rel: &Path, dirs: (&str, &str), right_file: &str, ds: &str) -> Option<Entry> {
        let right = replace_component(rel, dirs.0, dirs.1)?;
        self.pair(rel, with_name(&right, right_file), ds)
    }

    /// MPI Sintel stereo: `training/{clean,final}_left/SCENE/frame_NNNN.png`.
    fn sintel(&self, rel: &Path, pass: &str) -> Option<Entry> {
        let right_pass = pass.replace("_left", "_right");
        let mut e = self.pair(rel, replace_component(rel, pass, &right_pass)?, "sintel")?;
        e.split = split_of(rel, &["training", "test"]);
        e.disp_left = self.some_if(replace_component(rel, pass, "disparities")?);
        e.disp_format = e.disp_left.as_ref().map(|_| DispEncoding::SintelRgb);
        e.occ_left = self.some_if(replace_component(rel, pass, "occlusions")?);
        Some(e)
    }

    /// CREStereo's synthetic set: `SUBSET/NAME_left.jpg`, `NAME_left.disp.png`.
    fn crestereo(&self, rel: &Path, stem: &str) -> Option<Entry> {
        let disp = with_name(rel, &format!("{stem}_left.disp.png"));
        if !self.exists(&disp) {
            return None;
        }
        let mut e = self.pair(
            rel,
            with_name(rel, &format!("{stem}_right.jpg")),
            "crestereo",
        )?;
        e.split = Some(dir_name(rel).to_string()).filter(|s| !s.is_empty());
        e.disp_left = Some(disp);
        e.disp_right = self.some_if(with_name(rel, &format!("{stem}_right.disp.png")));
        e.disp_format = Some(DispEncoding::Png16);
        e.disp_scale = Some(32.0);
        Some(e)
    }

    /// InStereo2K: `{train/partN,test}/NNNNNN/left.png` with `left_disp.png`.
    fn instereo2k(&self, rel: &Path) -> Option<Entry> {
        let disp = with_name(rel, "left_disp.png");
        if !self.exists(&disp) {
            return None;
        }
        let mut e = self.pair(rel, with_name(rel, "right.png"), "instereo2k")?;
        e.split = split_of(rel, &["train", "test"]);
        e.disp_left = Some(disp);
        e.disp_right = self.some_if(with_name(rel, "right_disp.png"));
        e.disp_format = Some(DispEncoding::Png16);
        e.disp_scale = Some(100.0);
        Some(e)
    }

    /// A TartanAir pair: `image_{L}/NNNNNN_{L}.png` with `image_{R}/NNNNNN_{R}.png`, depth
    /// `depth_{L}/NNNNNN_{L}_depth.{ext}` and `depth_{R}/...` (80 / z, both releases).
    fn tartanair_pair(&self, rel: &Path, file: &str, t: &TartanAirCams) -> Option<Entry> {
        let (l, r) = t.cams;
        let stem = file.strip_suffix(&format!("_{l}.png"))?;
        let image_l = format!("image_{l}");
        let dirs = (image_l.as_str(), &*format!("image_{r}"));
        let mut e = self.twin(rel, dirs, &format!("{stem}_{r}.png"), t.dataset)?;
        e.split = split_of(rel, t.splits);
        let (ext, encoding) = t.depth;
        for (cam, disp) in [(l, &mut e.disp_left), (r, &mut e.disp_right)] {
            let dir = replace_component(rel, &image_l, &format!("depth_{cam}"))?;
            *disp = self.some_if(with_name(&dir, &format!("{stem}_{cam}_depth.{ext}")));
        }
        e.disp_format = Some(encoding);
        e.fx = Some(depth::TARTANAIR_FX);
        e.baseline = Some(depth::TARTANAIR_BASELINE_M);
        Some(e)
    }

    /// Virtual KITTI 2: `SceneNN/VARIATION/frames/rgb/Camera_0/rgb_NNNNN.jpg`.
    fn vkitti2(&self, rel: &Path, file: &str) -> Option<Entry> {
        if !has_component(rel, "frames") {
            return None;
        }
        let right = replace_component(rel, "Camera_0", "Camera_1")?;
        let mut e = self.pair(rel, right, "vkitti2")?;
        // SceneNN/VARIATION/frames/rgb/Camera_0/file: the variation is four levels up.
        let variation = rel.ancestors().nth(4);
        e.split = variation
            .and_then(|p| p.file_name())
            .map(|s| s.to_string_lossy().into_owned());
        let n = file.strip_prefix("rgb_")?.rsplit_once('.')?.0;
        let depth_of = |cam: &str| {
            let d = replace_component(rel, "rgb", "depth")?;
            let d = replace_component(&d, "Camera_0", cam)?;
            Some(with_name(&d, &format!("depth_{n}.png")))
        };
        e.disp_left = self.some_if(depth_of("Camera_0")?);
        e.disp_right = self.some_if(depth_of("Camera_1")?);
        e.calib = variation.and_then(|v| self.some_if(v.join("intrinsic.txt")));
        // Every camera of the release has fx 725.0087; a scene without its intrinsic.txt (it
        // ships in a separate archive) is read with that, never left without one.
        e.fx = Some(
            e.calib
                .as_ref()
                .and_then(|c| self.vkitti2_fx(c))
                .unwrap_or(depth::VKITTI2_FX),
        );
        e.disp_format = Some(DispEncoding::Vkitti2Depth);
        Some(e)
    }

    /// Spring: `{train,test}/NNNN/frame_left/frame_left_NNNN.png`.
    fn spring(&self, rel: &Path, file: &str) -> Option<Entry> {
        let n = file.strip_prefix("frame_left_")?.strip_suffix(".png")?;
        let dirs = ("frame_left", "frame_right");
        let mut e = self.twin(rel, dirs, &format!("frame_right_{n}.png"), "spring")?;
        e.split = split_of(rel, &["train", "test"]);
        let disp = |side: &str| {
            let d = replace_component(rel, "frame_left", &format!("disp1_{side}"))?;
            Some(with_name(&d, &format!("disp1_{side}_{n}.dsp5")))
        };
        e.disp_left = self.some_if(disp("left")?);
        e.disp_right = self.some_if(disp("right")?);
        e.disp_format = Some(DispEncoding::SpringDsp5);
        Some(e)
    }

    /// DrivingStereo: `{train,test}-left-image/[left-image-{half,full}-size/]SEQ/NAME.{jpg,png}`,
    /// the map at `-disparity-map/[disparity-map-{half,full}-size/]SEQ/NAME.png`: v / 256 at half
    /// size, v / 128 at full size.
    fn drivingstereo(&self, rel: &Path, side: &str) -> Option<Entry> {
        let left_dir = format!("{side}-left-image");
        let mut right = replace_component(rel, &left_dir, &format!("{side}-right-image"))?;
        let mut disp = replace_component(rel, &left_dir, &format!("{side}-disparity-map"))?;
        for size in ["half", "full"] {
            let sized = format!("left-image-{size}-size");
            if has_component(rel, &sized) {
                right = replace_component(&right, &sized, &format!("right-image-{size}-size"))?;
                disp = replace_component(&disp, &sized, &format!("disparity-map-{size}-size"))?;
            }
        }
        let mut e = self.pair(rel, right, "drivingstereo")?;
        e.split = Some(side.to_string());
        e.disp_left = self.some_if(disp.with_extension("png"));
        e.disp_format = e.disp_left.as_ref().map(|_| DispEncoding::Png16);
        e.disp_scale = e
            .disp_left
            .as_ref()
            .and_then(|d| crate::dataset::release_divisor("drivingstereo", d));
        Some(e)
    }

    /// Booster: `SCENE/camera_00/imN.png`, `SCENE/disp_00.npy`.
    fn booster(&self, rel: &Path) -> Option<Entry> {
        let right = replace_component(rel, "camera_00", "camera_02")?;
        let mut e = self.pair(rel, right, "booster")?;
        e.split = split_of(rel, &["train", "test"]);
        let scene = rel.parent()?.parent()?;
        e.disp_left = self.some_if(scene.join("disp_00.npy"));
        e.disp_right = self.some_if(scene.join("disp_02.npy"));
        e.disp_format = Some(DispEncoding::NpyZeroInvalid);
        Some(e)
    }

    /// UnrealStereo4K: `NNNNN/Image0/NNNNN.png`, `Disp0/NNNNN.npy`.
    fn unrealstereo4k(&self, rel: &Path) -> Option<Entry> {
        let right = replace_component(rel, "Image0", "Image1")?;
        let mut e = self.pair(rel, right, "unrealstereo4k")?;
        let disp = |d: &str| Some(replace_component(rel, "Image0", d)?.with_extension("npy"));
        e.disp_left = self.some_if(disp("Disp0")?);
        e.disp_right = self.some_if(disp("Disp1")?);
        Some(e)
    }

    /// Argoverse stereo: `rectified_stereo_images_v1.1/SPLIT/LOG/stereo_front_left_rect/
    /// stereo_front_left_rect_T.jpg`; the right image is the `stereo_front_right_rect_T'.jpg` of
    /// the nearest timestamp within half a frame (50 ms; the release's right timestamps differ
    /// from the left's, so no name matches), the disparity
    /// `disparity_maps_v1.1/SPLIT/LOG/stereo_front_left_rect_disparity/disparity_T.png`.
    fn argoverse(&self, rel: &Path, file: &str) -> Option<Entry> {
        let stamp = |name: &str, side: &str| -> Option<u64> {
            name.strip_prefix(&format!("stereo_front_{side}_rect_"))?
                .strip_suffix(".jpg")?
                .parse()
                .ok()
        };
        let t_left = stamp(file, "left")?;
        let t = file
            .strip_prefix("stereo_front_left_rect_")?
            .strip_suffix(".jpg")?;
        let left_dir = rel.parent()?;
        let right_dir = replace_component(
            left_dir,
            "stereo_front_left_rect",
            "stereo_front_right_rect",
        )?;
        const HALF_FRAME_NS: u64 = 50_000_000;
        let right_name = self
            .sorted_files(&right_dir)
            .iter()
            .filter_map(|n| Some((stamp(n, "right")?, n)))
            .filter(|(tr, _)| tr.abs_diff(t_left) <= HALF_FRAME_NS)
            .min_by_key(|(tr, _)| tr.abs_diff(t_left))
            .map(|(_, n)| n.clone())?;
        let mut e = self.pair(rel, right_dir.join(right_name), "argoverse")?;
        e.split = split_of(rel, &["train", "val", "test"]);
        let disp = replace_component(rel, "rectified_stereo_images_v1.1", "disparity_maps_v1.1")
            .and_then(|d| {
                replace_component(
                    &d,
                    "stereo_front_left_rect",
                    "stereo_front_left_rect_disparity",
                )
            })
            .map(|d| with_name(&d, &format!("disparity_{t}.png")));
        e.disp_left = disp.and_then(|d| self.some_if(d));
        e.disp_format = e.disp_left.as_ref().map(|_| DispEncoding::Png16);
        e.disp_scale = e.disp_left.as_ref().map(|_| 256.0);
        Some(e)
    }

    /// FoundationStereo FSD: `SCENE/left/rgb/NAME.jpg`, `SCENE/left/disparity/NAME.png`.
    fn fsd(&self, rel: &Path) -> Option<Entry> {
        let scene = rel.parent()?.parent()?.parent()?;
        let file = rel.file_name()?;
        let mut e = self.pair(rel, scene.join("right/rgb").join(file), "fsd")?;
        e.disp_left = self.some_if(
            scene
                .join("left/disparity")
                .join(file)
                .with_extension("png"),
        );
        e.disp_format = e.disp_left.as_ref().map(|_| DispEncoding::FsdRgb);
        Some(e)
    }

    /// IRS: `{Home,Office,Restaurant,Store}/SCENE/l_N.png` with `r_N.png` and the left view's
    /// disparity `d_N.exr` (float32 OpenEXR, read as stored); a directory without `d_N.exr` is
    /// not IRS.
    fn irs(&self, rel: &Path, n: &str) -> Option<Entry> {
        let disp = with_name(rel, &format!("d_{n}.exr"));
        if !self.exists(&disp) {
            return None;
        }
        let mut e = self.pair(rel, with_name(rel, &format!("r_{n}.png")), "irs")?;
        e.disp_left = Some(disp);
        Some(e)
    }

    /// SYNTHIA-SF: `SEQk/RGBLeft/NNNNNNN.png`, `RGBRight/`, both views' depth in
    /// `DepthLeft/` and `DepthRight/` (24-bit RGB, [`depth::decode_rgb24`]).
    fn synthia_sf(&self, rel: &Path) -> Option<Entry> {
        let mut e = self.twin(
            rel,
            ("RGBLeft", "RGBRight"),
            rel.file_name()?.to_str()?,
            "synthia-sf",
        )?;
        // The release ships both views' depth: where one is there, the other is named too, so
        // that a missing one is an error naming it when the frame is read (as SceneFlow's).
        let left = replace_component(rel, "RGBLeft", "DepthLeft")?;
        let right = replace_component(rel, "RGBLeft", "DepthRight")?;
        if self.exists(&left) | self.exists(&right) {
            e.disp_left = Some(left);
            e.disp_right = Some(right);
            e.disp_format = Some(DispEncoding::DepthRgb24);
            e.fx = Some(depth::SYNTHIA_SF_FX);
            e.baseline = Some(depth::SYNTHIA_SF_BASELINE_M);
        }
        Some(e)
    }

    /// ApolloScape stereo: `stereo_{train_00N,test}/camera_5/T_Camera_5.jpg`,
    /// `camera_6/T_Camera_6.jpg`, the left view's `disparity/T_Camera_5.png` (16-bit, v / 200).
    fn apolloscape(&self, rel: &Path, file: &str) -> Option<Entry> {
        let stem = file.strip_suffix("_Camera_5.jpg")?;
        let mut e = self.twin(
            rel,
            ("camera_5", "camera_6"),
            &format!("{stem}_Camera_6.jpg"),
            "apolloscape",
        )?;
        e.split = rel
            .components()
            .filter_map(|c| c.as_os_str().to_str())
            .find_map(|c| {
                if c.starts_with("stereo_train") {
                    Some("train")
                } else if c.starts_with("stereo_test") {
                    Some("test")
                } else {
                    None
                }
            })
            .map(str::to_string);
        let disp = replace_component(rel, "camera_5", "disparity")?.with_extension("png");
        e.disp_left = self.some_if(disp);
        if e.disp_left.is_some() {
            e.disp_format = Some(DispEncoding::Png16);
            e.disp_scale = Some(200.0);
        }
        Some(e)
    }

    /// StereoCarla: `VARIANT/townNN/baseline_BBB/rgb/NAME.png` (a right camera, `BBB` cm from
    /// the left) with the left camera's `left/rgb/NAME.png` and depth `left/depth/NAME.png`
    /// (centimetres). One sample per right camera, keyed by the right image: a left frame has a
    /// sample per baseline.
    fn stereocarla(&self, rel: &Path, cm: &str) -> Option<Entry> {
        // The release's folders: three digits, in centimetres (010, 054, 100, 200, 300).
        if cm.len() != 3 || !cm.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        let baseline_cm: u32 = cm.parse().ok().filter(|b| *b > 0)?;
        let town = rel.parent()?.parent()?.parent()?;
        let file = rel.file_name()?;
        let left = town.join("left/rgb").join(file);
        if !self.exists(&left) || !self.exists(rel) {
            return None;
        }
        let mut e = Entry::new(
            &self.name(rel, "stereocarla", None),
            left,
            rel.to_path_buf(),
        );
        e.key = rel.with_extension("").to_string_lossy().replace('\\', "/");
        e.disp_left = self.some_if(town.join("left/depth").join(file).with_extension("png"));
        if e.disp_left.is_some() {
            e.disp_format = Some(DispEncoding::DepthPngCm);
            e.fx = Some(depth::STEREOCARLA_FX);
            e.baseline = Some(f64::from(baseline_cm) / depth::CM_PER_M);
        }
        Some(e)
    }

    /// Holopix50k: `{train,val,test}/left/NAME_left.jpg` + `right/NAME_right.jpg`, no ground
    /// truth.
    fn holopix50k(&self, rel: &Path, file: &str) -> Option<Entry> {
        let stem = file.strip_suffix("_left.jpg")?;
        let right = format!("{stem}_right.jpg");
        let mut e = self.twin(rel, ("left", "right"), &right, "holopix50k")?;
        e.split = split_of(rel, &["train", "val", "test"]);
        Some(e)
    }
}
