//! The renderer π[G] (eq. 1–2): options, outputs, and the forward driver.

use rayon::prelude::*;

use crate::bin::{Bins, TILE, TileGrid, bin, split_lengths};
use crate::project::{Footprint, ProjCamera, Projection, Splat, footprint, project_gaussian};
use crate::rasterize::{ALPHA_MAX, TILE_PIXELS, TileState, TopK, blend_tile};
use crate::{Camera, DepthImage, Error, GaussianCloud, Image, Mask, PixelRect, Result, RgbImage};

/// Most contributors per pixel that [`RenderOptions::top_k`] may ask for.
pub const MAX_TOP_K: usize = 16;

/// How to render a view.
#[derive(Clone, Copy, Debug)]
pub struct RenderOptions<'a> {
    /// Colour behind the Gaussians, blended with the final transmittance.
    pub background: [f32; 3],
    /// Gaussians whose centre has camera z ≤ `near_m` are culled.
    pub near_m: f32,
    /// Gaussians whose centre has camera z ≥ `far_m` are culled.
    pub far_m: f32,
    /// Render only this sub-rectangle of the image (outputs are its size); `None` = whole image.
    pub region: Option<PixelRect>,
    /// Render only pixels where this full-image mask is true; others are left at zero and get no
    /// gradient. Tiles without a selected pixel cost nothing.
    pub mask: Option<&'a Mask>,
    /// Also return the `top_k` largest blend weights α_i T_i per pixel (for eq. 15), 0 = off.
    pub top_k: usize,
    /// Smallest α that is blended (3DGS: 1/255). Lowering it widens footprints; gradient
    /// checks lower it so the cut-off's jump does not swamp finite differences.
    pub min_alpha: f32,
}

impl Default for RenderOptions<'_> {
    fn default() -> Self {
        Self {
            background: [0.0; 3],
            near_m: 0.01,
            far_m: 1e4,
            region: None,
            mask: None,
            top_k: 0,
            min_alpha: crate::project::DEFAULT_MIN_ALPHA,
        }
    }
}

/// The heaviest contributors of each pixel: `k` (Gaussian index, blend weight α_i T_i) pairs
/// per pixel, heaviest first; unused slots hold index [`u32::MAX`] and weight 0.
#[derive(Clone, Debug, PartialEq)]
pub struct Contributors {
    /// Slots per pixel.
    pub k: usize,
    /// Row-major, `k` per pixel.
    pub ids: Vec<u32>,
    /// Row-major, `k` per pixel.
    pub weights: Vec<f32>,
    width: u32,
}

impl Contributors {
    /// Contributors of a `width`-wide region from row-major `ids` and `weights` (`k` per
    /// pixel), for other backends.
    ///
    /// # Errors
    /// [`Error::SizeMismatch`] when the lists are not `k` per pixel of whole rows, or `k` is 0
    /// or above [`MAX_TOP_K`].
    pub fn new(k: usize, width: u32, ids: Vec<u32>, weights: Vec<f32>) -> Result<Self> {
        let row = k * width as usize;
        if k == 0 || k > MAX_TOP_K || row == 0 || ids.len() % row != 0 || ids.len() != weights.len()
        {
            return Err(Error::SizeMismatch {
                what: "top-K contributors".into(),
                expected: format!("1..={MAX_TOP_K} slots per pixel of {width}-pixel rows"),
                got: format!("k {k}, {} ids, {} weights", ids.len(), weights.len()),
            });
        }
        Ok(Self {
            k,
            ids,
            weights,
            width,
        })
    }

    /// The (index, weight) pairs of pixel `(x, y)` of the rendered region, heaviest first.
    pub fn pixel(&self, x: u32, y: u32) -> impl Iterator<Item = (u32, f32)> + '_ {
        let i = (y as usize * self.width as usize + x as usize) * self.k;
        self.ids[i..i + self.k]
            .iter()
            .zip(&self.weights[i..i + self.k])
            .filter(|(id, _)| **id != u32::MAX)
            .map(|(id, w)| (*id, *w))
    }
}

/// Work counters of a render.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RenderStats {
    /// Gaussians that survived culling.
    pub visible: usize,
    /// (Gaussian, tile) pairs.
    pub intersections: usize,
    /// (pixel, Gaussian) evaluations of the blend loop.
    pub fragments: u64,
}

/// A rendered view, and what its backward pass needs.
#[derive(Clone, Debug)]
pub struct Render {
    /// Colour c_p (eq. 2) plus T_N·background.
    pub color: RgbImage,
    /// Depth d_p = Σ d_i α_i T_i exactly as eq. 2 (not normalised).
    pub depth: DepthImage,
    /// Accumulated alpha Σ α_i T_i = 1 − T_N.
    pub alpha: Image<f32>,
    /// Top-K contributors when [`RenderOptions::top_k`] > 0.
    pub contributors: Option<Contributors>,
    /// Work counters.
    pub stats: RenderStats,
    pub(crate) state: ViewState,
}

/// Who can run the backward pass of a view.
#[derive(Clone, Debug)]
pub(crate) enum ViewState {
    /// Rendered here: what [`Render::backward`] needs.
    Cpu(Box<ForwardState>),
    /// Rendered by another backend, which keeps its own state and knows the view by `tag`.
    Backend { tag: u64 },
}

/// What the backward pass reuses from the forward pass.
#[derive(Clone, Debug)]
pub(crate) struct ForwardState {
    pub cam: ProjCamera,
    pub grid: TileGrid,
    pub background: [f32; 3],
    pub n_gaussians: usize,
    pub splats: Vec<Splat>,
    pub footprints: Vec<Footprint>,
    pub bins: Bins,
    /// Tile-major, 256 per tile.
    pub t_final: Vec<f32>,
    pub last: Vec<u32>,
}

impl Render {
    /// A view rendered by another backend (e.g. splat-wgpu), which keeps the state of its
    /// backward pass itself and recognises the view by `tag`.
    ///
    /// # Errors
    /// [`Error::SizeMismatch`] when the images (and contributors) differ in size.
    pub fn from_backend(
        color: RgbImage,
        depth: DepthImage,
        alpha: Image<f32>,
        contributors: Option<Contributors>,
        stats: RenderStats,
        tag: u64,
    ) -> Result<Self> {
        let (w, h) = (color.width(), color.height());
        depth.check_size("backend depth image", w, h)?;
        alpha.check_size("backend alpha image", w, h)?;
        if let Some(c) = &contributors {
            if c.width != w || c.ids.len() != c.k * w as usize * h as usize {
                return Err(Error::SizeMismatch {
                    what: "backend top-K contributors".into(),
                    expected: format!("{} slots for {w}×{h} pixels", c.k),
                    got: format!("{} ids over {}-pixel rows", c.ids.len(), c.width),
                });
            }
        }
        Ok(Self {
            color,
            depth,
            alpha,
            contributors,
            stats,
            state: ViewState::Backend { tag },
        })
    }

    /// The tag of a view rendered by another backend ([`Render::from_backend`]); `None` for
    /// views rendered by splat-core.
    pub fn backend_tag(&self) -> Option<u64> {
        match self.state {
            ViewState::Cpu(_) => None,
            ViewState::Backend { tag } => Some(tag),
        }
    }

    /// Expected depth d_p / (1 − T_N) where alpha > `min_alpha`, else 0.
    pub fn normalized_depth(&self, min_alpha: f32) -> DepthImage {
        let data = self
            .depth
            .as_slice()
            .iter()
            .zip(self.alpha.as_slice())
            .map(|(&d, &a)| if a > min_alpha { d / a } else { 0.0 })
            .collect();
        Image::from_vec(self.depth.width(), self.depth.height(), data)
            .expect("same size as the depth image")
    }
}

fn invalid(reason: String) -> Error {
    Error::InvalidOption { reason }
}

/// Checks a render's inputs as [`render`] does, returning the region it covers (the whole
/// image without [`RenderOptions::region`]): the one definition of valid input that every
/// backend applies.
///
/// # Errors
/// As [`render`].
pub fn check_inputs(
    cloud: &GaussianCloud,
    camera: &Camera,
    opts: &RenderOptions,
) -> Result<PixelRect> {
    cloud.validate()?;
    if cloud.sh_degree() != 0 {
        return Err(Error::Unsupported {
            reason: format!(
                "rendering SH degree {} (this renderer evaluates degree 0; \
                 truncate the cloud's sh_rest to render it view-independently)",
                cloud.sh_degree()
            ),
        });
    }
    let k = camera.intrinsics;
    crate::Intrinsics::try_new(k.fx, k.fy, k.cx, k.cy, k.width, k.height)?;
    if !camera.camera_from_world.is_finite() {
        return Err(Error::InvalidPose {
            reason: "camera_from_world has non-finite entries".into(),
        });
    }
    if !(opts.near_m > 0.0 && opts.far_m > opts.near_m) {
        return Err(invalid(format!(
            "need 0 < near_m < far_m (near_m {}, far_m {})",
            opts.near_m, opts.far_m
        )));
    }
    if !opts.background.iter().all(|c| c.is_finite()) {
        return Err(invalid("background colour must be finite".into()));
    }
    if !(opts.min_alpha > 0.0 && opts.min_alpha < ALPHA_MAX) {
        return Err(invalid(format!(
            "min_alpha {} must lie in (0, {ALPHA_MAX})",
            opts.min_alpha
        )));
    }
    if opts.top_k > MAX_TOP_K {
        return Err(invalid(format!("top_k {} exceeds {MAX_TOP_K}", opts.top_k)));
    }
    let region = opts.region.unwrap_or(PixelRect::full(k.width, k.height));
    if !region.fits_in(k.width, k.height) {
        return Err(invalid(format!(
            "region {region:?} is empty or outside the {}×{} image",
            k.width, k.height
        )));
    }
    if let Some(mask) = opts.mask {
        mask.check_size("render mask", k.width, k.height)?;
    }
    Ok(region)
}

/// Projects Gaussian `i` of `cloud`.
fn project_index(cam: &ProjCamera, cloud: &GaussianCloud, i: usize) -> Option<Projection> {
    project_gaussian(
        cam,
        cloud.means[i],
        cloud.log_scales[i],
        cloud.rotations[i],
        cloud.opacity_logits[i],
        cloud.sh_dc[i],
    )
}

/// A Gaussian as the rasterizer sees it on screen: what other backends are checked against.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScreenSplat {
    /// Projected centre (pixels).
    pub mean: [f32; 2],
    /// Conic (inverse dilated screen covariance) `[a, b, c]` of `[[a, b], [b, c]]`.
    pub conic: [f32; 3],
    /// Opacity after the sigmoid.
    pub opacity: f32,
    /// Colour after the clamp at 0.
    pub color: [f32; 3],
    /// Camera-frame depth of the centre (m).
    pub depth: f32,
    /// Inclusive pixel box `[x0, y0, x1, y1]` where `o·G ≥ min_alpha`, clipped to the render
    /// region; `x1 < x0` or `y1 < y0` when it is off-screen.
    pub footprint: [i32; 4],
}

/// The projection stage of [`render`] alone: each Gaussian's screen splat, `None` when culled
/// (behind the near plane, beyond the far plane, transparent, degenerate or non-finite).
///
/// # Errors
/// As [`render`].
pub fn project_splats(
    cloud: &GaussianCloud,
    camera: &Camera,
    opts: &RenderOptions,
) -> Result<Vec<Option<ScreenSplat>>> {
    let region = check_inputs(cloud, camera, opts)?;
    let cam = ProjCamera::new(camera, opts.near_m, opts.far_m, opts.min_alpha);
    Ok((0..cloud.len())
        .into_par_iter()
        .map(|i| {
            let p = project_index(&cam, cloud, i)?;
            let f = footprint(&p, region, opts.min_alpha);
            let s = p.splat;
            Some(ScreenSplat {
                mean: [s.mx, s.my],
                conic: [s.a, s.b, s.c],
                opacity: s.opacity,
                color: s.color,
                depth: s.depth,
                footprint: [f.x0, f.y0, f.x1, f.y1],
            })
        })
        .collect())
}

/// Renders colour, depth and alpha of `cloud` seen by `camera` (eq. 1–2).
///
/// # Errors
/// [`Error::SizeMismatch`] for inconsistent cloud arrays or a mask of the wrong size,
/// [`Error::Unsupported`] for SH degree > 0, [`Error::InvalidIntrinsics`] /
/// [`Error::InvalidPose`] for a bad camera, [`Error::InvalidOption`] for bad options.
/// Non-finite or degenerate Gaussians are not errors: they are culled.
pub fn render(cloud: &GaussianCloud, camera: &Camera, opts: &RenderOptions) -> Result<Render> {
    let region = check_inputs(cloud, camera, opts)?;
    let cam = ProjCamera::new(camera, opts.near_m, opts.far_m, opts.min_alpha);
    let grid = TileGrid::new(region);
    let (splats, footprints) = project_all(&cam, cloud, region, opts.min_alpha);
    let depths: Vec<f32> = splats.iter().map(|s| s.depth).collect();
    let selection = Selection {
        region,
        mask: opts.mask,
    };
    let bins = bin(
        &grid,
        &footprints,
        &depths,
        selection.active_tiles(&grid).as_deref(),
    );
    let blended = blend_tiles(&grid, &bins, &splats, &footprints, &selection, opts);

    // Tile-major → row-major images of the region; unselected pixels stay zero.
    let selected = |j: usize| {
        let (x, y) = grid.origin(j / TILE_PIXELS);
        let p = j % TILE_PIXELS;
        selection.contains(x + (p % TILE) as i32, y + (p / TILE) as i32)
    };
    let alpha = gather(&grid, 0.0, |j| {
        selected(j).then(|| 1.0 - blended.t_final[j])
    });
    let depth_img = gather(&grid, 0.0, |j| selected(j).then(|| blended.depth[j]));
    let color_img = gather(&grid, [0.0; 3], |j| selected(j).then(|| blended.color[j]));
    let contributors = (opts.top_k > 0).then(|| blended.contributors(&grid, region, opts.top_k));

    let visible = footprints.iter().filter(|f| !f.is_empty()).count();
    Ok(Render {
        color: color_img,
        depth: depth_img,
        alpha,
        contributors,
        stats: RenderStats {
            visible,
            intersections: bins.ids.len(),
            fragments: blended.fragments,
        },
        state: ViewState::Cpu(Box::new(ForwardState {
            cam,
            grid,
            background: opts.background,
            n_gaussians: cloud.len(),
            splats,
            footprints,
            bins,
            t_final: blended.t_final,
            last: blended.last,
        })),
    })
}

/// Stage 1 of [`render`]: every Gaussian's splat and footprint (empty when culled).
fn project_all(
    cam: &ProjCamera,
    cloud: &GaussianCloud,
    region: PixelRect,
    min_alpha: f32,
) -> (Vec<Splat>, Vec<Footprint>) {
    (0..cloud.len())
        .into_par_iter()
        .map(|i| {
            project_index(cam, cloud, i).map_or((Splat::default(), Footprint::EMPTY), |p| {
                (p.splat, footprint(&p, region, min_alpha))
            })
        })
        .unzip()
}

/// The pixels a render computes: those of the region the mask (if any) selects.
struct Selection<'a> {
    region: PixelRect,
    mask: Option<&'a Mask>,
}

impl Selection<'_> {
    fn contains(&self, x: i32, y: i32) -> bool {
        let r = self.region;
        let inside = x < (r.x + r.width) as i32 && y < (r.y + r.height) as i32;
        inside && self.mask.is_none_or(|m| *m.get(x as u32, y as u32))
    }

    /// With a mask, whether each tile has a selected pixel (tiles without get no keys).
    fn active_tiles(&self, grid: &TileGrid) -> Option<Vec<bool>> {
        self.mask.map(|_| {
            (0..grid.len())
                .into_par_iter()
                .map(|t| {
                    let (ox, oy) = grid.origin(t);
                    (0..TILE_PIXELS)
                        .any(|p| self.contains(ox + (p % TILE) as i32, oy + (p / TILE) as i32))
                })
                .collect()
        })
    }
}

/// Stage 2 of [`render`]: the per-pixel results of blending every tile, tile-major.
struct Blended {
    color: Vec<[f32; 3]>,
    depth: Vec<f32>,
    t_final: Vec<f32>,
    last: Vec<u32>,
    top_ids: Vec<u32>,
    top_w: Vec<f32>,
    fragments: u64,
}

/// Blends the binned splats of every tile in parallel (eq. 2).
fn blend_tiles(
    grid: &TileGrid,
    bins: &Bins,
    splats: &[Splat],
    footprints: &[Footprint],
    selection: &Selection<'_>,
    opts: &RenderOptions,
) -> Blended {
    let n_tiles = grid.len();
    let k = opts.top_k;
    let mut color = vec![[0.0f32; 3]; n_tiles * TILE_PIXELS];
    let mut depth = vec![0.0f32; n_tiles * TILE_PIXELS];
    let mut t_final = vec![1.0f32; n_tiles * TILE_PIXELS];
    let mut last = vec![0u32; n_tiles * TILE_PIXELS];
    let mut top_ids = vec![u32::MAX; n_tiles * TILE_PIXELS * k];
    let mut top_w = vec![0.0f32; n_tiles * TILE_PIXELS * k];
    let top_chunk = (TILE_PIXELS * k).max(1);
    let mut top_ids_chunks: Vec<&mut [u32]> = if k > 0 {
        top_ids.chunks_mut(top_chunk).collect()
    } else {
        (0..n_tiles).map(|_| &mut [][..]).collect()
    };
    let mut top_w_chunks: Vec<&mut [f32]> = if k > 0 {
        top_w.chunks_mut(top_chunk).collect()
    } else {
        (0..n_tiles).map(|_| &mut [][..]).collect()
    };

    let fragments: u64 = color
        .par_chunks_mut(TILE_PIXELS)
        .zip(depth.par_chunks_mut(TILE_PIXELS))
        .zip(t_final.par_chunks_mut(TILE_PIXELS))
        .zip(last.par_chunks_mut(TILE_PIXELS))
        .zip(
            top_ids_chunks
                .par_iter_mut()
                .zip(top_w_chunks.par_iter_mut()),
        )
        .enumerate()
        .map(
            |(t, ((((color, depth), t_out), last_out), (ids_out, w_out)))| {
                let origin = grid.origin(t);
                let (start, end) = bins.ranges[t];
                let mut st = TileState::new(|c, r| {
                    selection.contains(origin.0 + c as i32, origin.1 + r as i32)
                });
                if st.n_alive == 0 {
                    return 0;
                }
                let top = (k > 0).then_some(TopK {
                    k,
                    ids: ids_out,
                    weights: w_out,
                });
                let frags = blend_tile(
                    &mut st,
                    origin,
                    &bins.ids[start..end],
                    splats,
                    footprints,
                    opts.min_alpha,
                    top,
                );
                for p in 0..TILE_PIXELS {
                    let (r, c) = (p / TILE, p % TILE);
                    let tn = st.t[r][c];
                    color[p] =
                        std::array::from_fn(|ch| st.color[ch][r][c] + tn * opts.background[ch]);
                    depth[p] = st.depth[r][c];
                    t_out[p] = tn;
                    last_out[p] = st.last[r][c];
                }
                frags
            },
        )
        .sum();
    drop(top_ids_chunks);
    drop(top_w_chunks);
    Blended {
        color,
        depth,
        t_final,
        last,
        top_ids,
        top_w,
        fragments,
    }
}

impl Blended {
    /// The top-K contributors of every region pixel, row-major.
    fn contributors(&self, grid: &TileGrid, region: PixelRect, k: usize) -> Contributors {
        let n = region.width as usize * region.height as usize;
        let mut ids = vec![u32::MAX; n * k];
        let mut weights = vec![0.0; n * k];
        for i in 0..n {
            if let Some(j) = tile_major_index(grid, i) {
                ids[i * k..(i + 1) * k].copy_from_slice(&self.top_ids[j * k..(j + 1) * k]);
                weights[i * k..(i + 1) * k].copy_from_slice(&self.top_w[j * k..(j + 1) * k]);
            }
        }
        Contributors {
            k,
            ids,
            weights,
            width: region.width,
        }
    }
}

/// A region-sized image whose pixel `i` is `f(tile-major index of i)`, or `zero` for `None`.
fn gather<T: Copy + Send + Sync>(
    grid: &TileGrid,
    zero: T,
    f: impl Fn(usize) -> Option<T> + Sync,
) -> Image<T> {
    let (w, h) = (grid.region.width, grid.region.height);
    let data = (0..w as usize * h as usize)
        .into_par_iter()
        .map(|i| tile_major_index(grid, i).and_then(&f).unwrap_or(zero))
        .collect();
    Image::from_vec(w, h, data).expect("region-sized")
}

/// Tile-major index of row-major region pixel `i`.
pub(crate) fn tile_major_index(grid: &TileGrid, i: usize) -> Option<usize> {
    let w = grid.region.width as usize;
    let (x, y) = (i % w, i / w);
    if y >= grid.region.height as usize {
        return None;
    }
    let t = (y / TILE) * grid.tiles_x + x / TILE;
    Some(t * TILE_PIXELS + (y % TILE) * TILE + x % TILE)
}

/// Splits per-intersection storage into one slice per tile.
pub(crate) fn per_tile<'a, T>(bins: &Bins, data: &'a mut [T]) -> Vec<&'a mut [T]> {
    split_lengths(data, bins.ranges.iter().map(|r| r.1 - r.0))
}
