//! `same observe --rgb IMG --depth DEPTH --intrinsics K.json [--out obs.json] [--synthetic]`:
//! one registered RGB-D frame to a `BodyObservation` in `camera` (BlazePose landmarks in 2D
//! and 3D, the skin mesh), through the same `same_edge::camera::Observer` the edge agent
//! uses.
//!
//! `IMG` is an 8-bit PNG; `DEPTH` a 16-bit grey PNG of millimetres (0 = missing, as `same
//! synth` writes it) or raw little-endian `u16` millimetres (`.raw`, the intrinsics' size);
//! `K.json` the `Intrinsics` (`width`, `height`, `fx`, `fy`, `cx`, `cy`, pixels). Prints a
//! summary, writes the observation as JSON to `--out` (else to standard output with
//! `--json`).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use same_edge::camera::{DepthImage, MODEL_DIR_NAME, Observer, frame, image, png};
use same_schemas::{
    BedId, DepthStatus, Envelope, Intrinsics, Route, SessionId, SiteId, SkinSurface, Validate,
};

/// Options of `same observe`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Colour image (8-bit PNG).
    #[arg(long)]
    pub rgb: PathBuf,
    /// Depth registered to the colour image: 16-bit millimetre PNG, or raw u16 LE (`.raw`).
    #[arg(long)]
    pub depth: PathBuf,
    /// Intrinsics JSON (`Intrinsics`: width, height, fx, fy, cx, cy in pixels).
    #[arg(long)]
    pub intrinsics: PathBuf,
    /// Write the observation here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the observation as JSON on standard output.
    #[arg(long)]
    pub json: bool,
    /// The frame is rendered (labels the observation synthetic).
    #[arg(long)]
    pub synthetic: bool,
    /// Models directory (default `$SAME_MODELS_DIR`, else `~/.cache/same/models`).
    #[arg(long)]
    pub models_dir: Option<PathBuf>,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let models = args
        .models_dir
        .clone()
        .unwrap_or_else(same_schemas::local::models_dir);
    let observer = Observer::load(&models.join(MODEL_DIR_NAME)).with_context(|| {
        format!(
            "loading BlazePose (run `same models fetch`) from {}",
            models.display()
        )
    })?;
    let k: Intrinsics = serde_json::from_slice(
        &std::fs::read(&args.intrinsics)
            .with_context(|| format!("reading {}", args.intrinsics.display()))?,
    )
    .with_context(|| format!("{}: not an Intrinsics JSON", args.intrinsics.display()))?;
    k.validate()
        .with_context(|| format!("{}: invalid intrinsics", args.intrinsics.display()))?;
    // Each PNG's header is checked against the intrinsics before its pixels are decoded.
    let limits = png::Limits::for_intrinsics(&k);
    let rgb = image::read_png(&args.rgb, &limits)
        .with_context(|| format!("reading {}", args.rgb.display()))?;
    let bytes =
        std::fs::read(&args.depth).with_context(|| format!("reading {}", args.depth.display()))?;
    let depth = if args
        .depth
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("raw"))
    {
        let mm: Vec<u16> = bytes
            .chunks_exact(2)
            .map(|c| u16::from_le_bytes([c[0], c[1]]))
            .collect();
        DepthImage::from_millimetres(k.width as usize, k.height as usize, &mm)?
    } else {
        frame::depth_png(&bytes, &limits)
            .with_context(|| format!("reading {}", args.depth.display()))?
    };
    let route = Route {
        site: SiteId::na(),
        bed: BedId::na(),
        session: SessionId::na(),
    };
    let envelope = Envelope::new(route, crate::producer("same-observe"));
    let obs = observer.observe_images(&rgb, &depth, &k, args.synthetic, envelope)?;
    obs.validate().context("the observation")?;
    let count = |s: DepthStatus| obs.keypoints_3d.iter().filter(|k| k.depth == s).count();
    let (vertices, triangles) = match &obs.skin {
        Some(SkinSurface::Mesh { mesh }) => (mesh.vertices.len(), mesh.triangles.len()),
        _ => (0, 0),
    };
    eprintln!(
        "{}observation: {} landmarks ({} measured, {} missing, {} inconsistent depth), skin mesh {} vertices {} triangles, frame camera",
        if obs.synthetic { "synthetic " } else { "" },
        obs.keypoints_3d.len(),
        count(DepthStatus::Measured),
        count(DepthStatus::Missing),
        count(DepthStatus::Inconsistent),
        vertices,
        triangles
    );
    for l in &obs.envelope.latencies {
        eprintln!("  {:<10} {:8.1} ms", l.stage, l.duration_ns as f64 / 1e6);
    }
    let text = serde_json::to_string_pretty(&obs)?;
    if let Some(out) = &args.out {
        std::fs::write(out, &text).with_context(|| format!("writing {}", out.display()))?;
        eprintln!("wrote {}", out.display());
    }
    if args.json {
        println!("{text}");
    }
    Ok(ExitCode::SUCCESS)
}
