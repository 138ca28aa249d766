//! Image augmentations of time-contrastive learning (DESIGN §2, stage 1): the positive of a
//! TCL triplet is its anchor frame augmented, so the moment tokens learn to tell moments apart
//! by what changed in the scene, not by lighting or sensor noise.
//!
//! Each augmentation is drawn independently with its own probability; [`AugmentParams::draw`]
//! draws them all (noise included, as a seed) and [`AugmentParams::apply_f32`] is then a pure
//! function, so a drawn augmentation can be logged, tested and replayed exactly. Images are HWC
//! with values in 0..1 (`f32`) or RGB8; they are applied in the order color jitter, gamma,
//! grayscale, blur, erase, noise, clamping to 0..1 after each.
//!
//! Ranges DESIGN leaves open, chosen small for 64×64 frames: gamma γ ~ U(0.8, 1.2), blur
//! σ ~ U(0.1, 1.0) px (kernel radius ⌈3σ⌉), erase a rectangle of 2–10 % of the image with aspect
//! ratio 0.5–2 filled with 0 (torchvision's `RandomErasing` default).

use image::RgbImage;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Probabilities and ranges; [`Default`] is DESIGN §2's TCL recipe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AugmentConfig {
    /// Brightness, contrast and saturation jitter, applied together with this probability.
    pub color_p: f64,
    /// Each of the three factors is drawn from U(lo, hi).
    pub color_range: (f32, f32),
    pub blur_p: f64,
    pub blur_sigma: (f32, f32),
    pub grayscale_p: f64,
    pub gamma_p: f64,
    pub gamma_range: (f32, f32),
    pub erase_p: f64,
    /// Fraction of the image area the erased rectangle covers.
    pub erase_area: (f32, f32),
    /// Width / height of the erased rectangle.
    pub erase_aspect: (f32, f32),
    pub erase_value: f32,
    pub noise_p: f64,
    /// Standard deviation of the additive Gaussian noise, in 0..1 units.
    pub noise_sigma: f32,
}

impl Default for AugmentConfig {
    fn default() -> Self {
        AugmentConfig {
            color_p: 0.5,
            color_range: (0.9, 1.1),
            blur_p: 0.1,
            blur_sigma: (0.1, 1.0),
            grayscale_p: 0.05,
            gamma_p: 0.3,
            gamma_range: (0.8, 1.2),
            erase_p: 0.1,
            erase_area: (0.02, 0.1),
            erase_aspect: (0.5, 2.0),
            erase_value: 0.0,
            noise_p: 0.3,
            noise_sigma: 4.0 / 255.0,
        }
    }
}

/// Factors of the color jitter: `x·b`, then contrast about the mean gray level, then
/// saturation about each pixel's gray level (torchvision's definitions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColorJitter {
    pub brightness: f32,
    pub contrast: f32,
    pub saturation: f32,
}

/// The erased rectangle, in pixels, and the value (0..1) it is filled with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Erase {
    pub top: usize,
    pub left: usize,
    pub height: usize,
    pub width: usize,
    pub value: f32,
}

/// Gaussian noise: its σ and the seed of its per-pixel draws.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    pub sigma: f32,
    pub seed: u64,
}

/// One drawn augmentation; `None`/`false` means that part is not applied.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AugmentParams {
    pub color: Option<ColorJitter>,
    pub gamma: Option<f32>,
    pub grayscale: bool,
    pub blur_sigma: Option<f32>,
    pub erase: Option<Erase>,
    pub noise: Option<Noise>,
}

fn uniform<R: Rng + ?Sized>(rng: &mut R, (lo, hi): (f32, f32)) -> f32 {
    lo + (hi - lo) * rng.random::<f32>()
}

fn luma(r: f32, g: f32, b: f32) -> f32 {
    0.299 * r + 0.587 * g + 0.114 * b
}

impl AugmentParams {
    /// Nothing applied.
    pub fn identity() -> Self {
        Self::default()
    }

    pub fn is_identity(&self) -> bool {
        *self == Self::default()
    }

    /// Draws every augmentation independently for an image of `height`×`width`.
    pub fn draw<R: Rng + ?Sized>(
        cfg: &AugmentConfig,
        height: usize,
        width: usize,
        rng: &mut R,
    ) -> Self {
        // Every random number is drawn whether or not its augmentation fires, so the stream of
        // draws (and thus what follows) does not depend on earlier outcomes.
        let p = |rng: &mut R, p: f64| rng.random::<f64>() < p;
        let color_on = p(rng, cfg.color_p);
        let color = ColorJitter {
            brightness: uniform(rng, cfg.color_range),
            contrast: uniform(rng, cfg.color_range),
            saturation: uniform(rng, cfg.color_range),
        };
        let gamma_on = p(rng, cfg.gamma_p);
        let gamma = uniform(rng, cfg.gamma_range);
        let grayscale = p(rng, cfg.grayscale_p);
        let blur_on = p(rng, cfg.blur_p);
        let blur = uniform(rng, cfg.blur_sigma);
        let erase_on = p(rng, cfg.erase_p);
        let area = uniform(rng, cfg.erase_area) * (height * width) as f32;
        let aspect = uniform(rng, cfg.erase_aspect);
        let (u, v) = (rng.random::<f32>(), rng.random::<f32>());
        let noise_on = p(rng, cfg.noise_p);
        let seed = rng.random::<u64>();

        let eh = ((area / aspect).sqrt().round() as usize).clamp(1, height.max(1));
        let ew = ((area * aspect).sqrt().round() as usize).clamp(1, width.max(1));
        let erase = Erase {
            top: ((height.saturating_sub(eh)) as f32 * u) as usize,
            left: ((width.saturating_sub(ew)) as f32 * v) as usize,
            height: eh,
            width: ew,
            value: cfg.erase_value,
        };
        AugmentParams {
            color: color_on.then_some(color),
            gamma: gamma_on.then_some(gamma),
            grayscale,
            blur_sigma: blur_on.then_some(blur),
            erase: (erase_on && height > 0 && width > 0).then_some(erase),
            noise: noise_on.then_some(Noise {
                sigma: cfg.noise_sigma,
                seed,
            }),
        }
    }

    /// Applies to an HWC RGB image with values in 0..1, in place. Panics if
    /// `img.len() != height·width·3` (a caller bug).
    pub fn apply_f32(&self, img: &mut [f32], height: usize, width: usize) {
        assert_eq!(
            img.len(),
            height * width * 3,
            "image is not {height}×{width}×3"
        );
        let clamp = |img: &mut [f32]| img.iter_mut().for_each(|x| *x = x.clamp(0.0, 1.0));
        if let Some(c) = self.color {
            img.iter_mut().for_each(|x| *x *= c.brightness);
            clamp(img);
            let n = (height * width).max(1) as f32;
            let mean = img
                .chunks_exact(3)
                .map(|p| luma(p[0], p[1], p[2]))
                .sum::<f32>()
                / n;
            img.iter_mut()
                .for_each(|x| *x = (*x - mean) * c.contrast + mean);
            clamp(img);
            for p in img.chunks_exact_mut(3) {
                let g = luma(p[0], p[1], p[2]);
                p.iter_mut().for_each(|x| *x = g + (*x - g) * c.saturation);
            }
            clamp(img);
        }
        if let Some(g) = self.gamma {
            img.iter_mut().for_each(|x| *x = x.powf(g));
        }
        if self.grayscale {
            for p in img.chunks_exact_mut(3) {
                let g = luma(p[0], p[1], p[2]).clamp(0.0, 1.0);
                p.fill(g);
            }
        }
        if let Some(sigma) = self.blur_sigma {
            gaussian_blur(img, height, width, sigma);
        }
        if let Some(r) = self.erase {
            for y in r.top..(r.top + r.height).min(height) {
                let row = &mut img[(y * width + r.left.min(width)) * 3
                    ..(y * width + (r.left + r.width).min(width)) * 3];
                row.fill(r.value);
            }
        }
        if let Some(n) = self.noise {
            let mut rng = StdRng::seed_from_u64(n.seed);
            if let Ok(normal) = Normal::new(0.0f32, n.sigma) {
                img.iter_mut().for_each(|x| *x += normal.sample(&mut rng));
            }
            clamp(img);
        }
    }

    /// Applies to an RGB8 image, rounding back to 8 bits (σ = 4/255 noise survives rounding).
    pub fn apply_rgb8(&self, img: &RgbImage) -> RgbImage {
        let (w, h) = img.dimensions();
        let mut f: Vec<f32> = img.as_raw().iter().map(|&b| b as f32 / 255.0).collect();
        self.apply_f32(&mut f, h as usize, w as usize);
        let bytes = f
            .iter()
            .map(|&x| (x * 255.0).round().clamp(0.0, 255.0) as u8)
            .collect();
        RgbImage::from_raw(w, h, bytes).unwrap_or_else(|| img.clone())
    }
}

/// Draws an augmentation for `img` and applies it; returns what was applied too.
pub fn augment_rgb8<R: Rng + ?Sized>(
    img: &RgbImage,
    cfg: &AugmentConfig,
    rng: &mut R,
) -> (RgbImage, AugmentParams) {
    let params = AugmentParams::draw(cfg, img.height() as usize, img.width() as usize, rng);
    (params.apply_rgb8(img), params)
}

/// Separable Gaussian blur, edges clamped, radius ⌈3σ⌉.
fn gaussian_blur(img: &mut [f32], height: usize, width: usize, sigma: f32) {
    if sigma <= 0.0 || height == 0 || width == 0 {
        return;
    }
    let radius = (3.0 * sigma).ceil() as isize;
    let mut kernel: Vec<f32> = (-radius..=radius)
        .map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp())
        .collect();
    let total: f32 = kernel.iter().sum();
    kernel.iter_mut().for_each(|k| *k /= total);
    let mut tmp = vec![0.0f32; img.len()];
    let pass = |src: &[f32], dst: &mut [f32], horizontal: bool| {
        for y in 0..height {
            for x in 0..width {
                let mut acc = [0.0f32; 3];
                for (k, &wgt) in kernel.iter().enumerate() {
                    let o = k as isize - radius;
                    let (sy, sx) = if horizontal {
                        (y, (x as isize + o).clamp(0, width as isize - 1) as usize)
                    } else {
                        ((y as isize + o).clamp(0, height as isize - 1) as usize, x)
                    };
                    let s = &src[(sy * width + sx) * 3..][..3];
                    for c in 0..3 {
                        acc[c] += wgt * s[c];
                    }
                }
                dst[(y * width + x) * 3..][..3].copy_from_slice(&acc);
            }
        }
    };
    pass(img, &mut tmp, true);
    pass(&tmp, img, false);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn test_image() -> RgbImage {
        RgbImage::from_fn(64, 64, |x, y| {
            image::Rgb([(x * 4) as u8, (y * 4) as u8, ((x + y) * 2) as u8])
        })
    }

    #[test]
    fn draws_stay_in_their_ranges_at_their_rates() {
        let cfg = AugmentConfig::default();
        let mut rng = StdRng::seed_from_u64(7);
        let n = 20_000;
        let (mut color, mut blur, mut gray, mut gamma, mut erase, mut noise) = (0, 0, 0, 0, 0, 0);
        for _ in 0..n {
            let p = AugmentParams::draw(&cfg, 64, 64, &mut rng);
            if let Some(c) = p.color {
                color += 1;
                for f in [c.brightness, c.contrast, c.saturation] {
                    assert!((0.9..=1.1).contains(&f), "{f}");
                }
            }
            if let Some(s) = p.blur_sigma {
                blur += 1;
                assert!((0.1..=1.0).contains(&s));
            }
            if let Some(g) = p.gamma {
                gamma += 1;
                assert!((0.8..=1.2).contains(&g));
            }
            if let Some(e) = p.erase {
                erase += 1;
                let frac = (e.height * e.width) as f32 / (64.0 * 64.0);
                assert!((0.01..=0.12).contains(&frac), "erase covers {frac}");
                assert!(e.top + e.height <= 64 && e.left + e.width <= 64);
            }
            if let Some(z) = p.noise {
                noise += 1;
                assert_eq!(z.sigma, 4.0 / 255.0);
            }
            gray += p.grayscale as usize;
        }
        let rate = |k: usize| k as f64 / n as f64;
        // 4σ of a binomial rate at n = 20 000 is under 0.015
        for (got, want, what) in [
            (rate(color), 0.5, "color"),
            (rate(blur), 0.1, "blur"),
            (rate(gray), 0.05, "grayscale"),
            (rate(gamma), 0.3, "gamma"),
            (rate(erase), 0.1, "erase"),
            (rate(noise), 0.3, "noise"),
        ] {
            assert!(
                (got - want).abs() < 0.015,
                "{what}: rate {got}, expected {want}"
            );
        }
    }

    #[test]
    fn identity_leaves_the_image_unchanged() {
        let img = test_image();
        assert_eq!(AugmentParams::identity().apply_rgb8(&img), img);
        let mut cfg = AugmentConfig::default();
        (
            cfg.color_p,
            cfg.blur_p,
            cfg.grayscale_p,
            cfg.gamma_p,
            cfg.erase_p,
            cfg.noise_p,
        ) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let mut rng = StdRng::seed_from_u64(1);
        assert!((0..100).all(|_| AugmentParams::draw(&cfg, 64, 64, &mut rng).is_identity()));
    }

    #[test]
    fn the_same_seed_gives_the_same_augmentation() {
        let img = test_image();
        let cfg = AugmentConfig {
            noise_p: 1.0,
            color_p: 1.0,
            ..AugmentConfig::default()
        };
        let a = augment_rgb8(&img, &cfg, &mut StdRng::seed_from_u64(3));
        let b = augment_rgb8(&img, &cfg, &mut StdRng::seed_from_u64(3));
        assert_eq!(a.1, b.1);
        assert_eq!(a.0, b.0);
        assert_ne!(a.0, img);
    }

    #[test]
    fn each_augmentation_does_what_it_says() {
        let img = test_image();
        let gray = AugmentParams {
            grayscale: true,
            ..Default::default()
        }
        .apply_rgb8(&img);
        assert!(gray.pixels().all(|p| p[0] == p[1] && p[1] == p[2]));

        let e = Erase {
            top: 10,
            left: 20,
            height: 5,
            width: 7,
            value: 0.0,
        };
        let erased = AugmentParams {
            erase: Some(e),
            ..Default::default()
        }
        .apply_rgb8(&img);
        for (x, y, p) in erased.enumerate_pixels() {
            let inside = (20..27).contains(&x) && (10..15).contains(&y);
            assert_eq!(
                p.0 == [0, 0, 0],
                inside || img.get_pixel(x, y).0 == [0, 0, 0],
                "pixel ({x}, {y})"
            );
        }

        let bright = AugmentParams {
            color: Some(ColorJitter {
                brightness: 1.1,
                contrast: 1.0,
                saturation: 1.0,
            }),
            ..Default::default()
        }
        .apply_rgb8(&img);
        assert_eq!(bright.get_pixel(10, 10)[0], (40.0f32 * 1.1).round() as u8);

        let mut f: Vec<f32> = vec![0.25; 8 * 8 * 3];
        AugmentParams {
            gamma: Some(2.0),
            ..Default::default()
        }
        .apply_f32(&mut f, 8, 8);
        assert!(f.iter().all(|&x| (x - 0.0625).abs() < 1e-6));

        // blur keeps a constant image constant and spreads an impulse
        let mut c = vec![0.5f32; 16 * 16 * 3];
        AugmentParams {
            blur_sigma: Some(1.0),
            ..Default::default()
        }
        .apply_f32(&mut c, 16, 16);
        assert!(c.iter().all(|&x| (x - 0.5).abs() < 1e-5));
        let mut imp = vec![0.0f32; 16 * 16 * 3];
        imp[(8 * 16 + 8) * 3] = 1.0;
        AugmentParams {
            blur_sigma: Some(1.0),
            ..Default::default()
        }
        .apply_f32(&mut imp, 16, 16);
        let total: f32 = imp.iter().sum();
        assert!(
            (total - 1.0).abs() < 1e-4
                && imp[(8 * 16 + 8) * 3] < 0.5
                && imp[(8 * 16 + 9) * 3] > 0.0
        );
    }

    #[test]
    fn noise_has_the_configured_sigma_and_values_stay_in_range() {
        let mut f = vec![0.5f32; 64 * 64 * 3];
        AugmentParams {
            noise: Some(Noise {
                sigma: 4.0 / 255.0,
                seed: 9,
            }),
            ..Default::default()
        }
        .apply_f32(&mut f, 64, 64);
        let n = f.len() as f32;
        let mean = f.iter().sum::<f32>() / n;
        let sd = (f.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / n).sqrt();
        assert!(
            (mean - 0.5).abs() < 1e-3 && (sd * 255.0 - 4.0).abs() < 0.2,
            "mean {mean}, sd·255 {}",
            sd * 255.0
        );

        let cfg = AugmentConfig {
            color_p: 1.0,
            color_range: (0.0, 3.0),
            gamma_p: 1.0,
            noise_p: 1.0,
            noise_sigma: 0.5,
            blur_p: 1.0,
            erase_p: 1.0,
            ..AugmentConfig::default()
        };
        let mut rng = StdRng::seed_from_u64(5);
        for _ in 0..20 {
            let mut f: Vec<f32> = test_image()
                .as_raw()
                .iter()
                .map(|&b| b as f32 / 255.0)
                .collect();
            AugmentParams::draw(&cfg, 64, 64, &mut rng).apply_f32(&mut f, 64, 64);
            assert!(f.iter().all(|x| (0.0..=1.0).contains(x)));
        }
    }
}
