//! The schedule against the reference values, respacing against the reference map, and
//! the sampler on problems whose answer is known in closed form.

use candle_core::{DType, Device, Result, Tensor};
use ghop::diffusion::{
    ddim_sample, guide, seeded_noise, Denoiser, Guided, Schedule, SAMPLING_STEPS, STEPS,
};

#[test]
fn schedule_matches_the_reference() {
    let s = Schedule::ghop();
    assert_eq!(s.len(), STEPS);
    assert!((s.betas[0] - 0.0015).abs() < 1e-15);
    assert!((s.betas[STEPS - 1] - 0.0195).abs() < 1e-15);
    assert!((s.alphas_cumprod[0] - 0.9985).abs() < 1e-12);
    let last = s.alphas_cumprod[STEPS - 1];
    assert!((last - 1.423e-4).abs() < 0.001e-4, "{last}");
    // Respaced: the kept steps keep their cumulative products.
    let r = s.respaced(SAMPLING_STEPS);
    for (i, t) in [(0, 0), (25, 252), (50, 505), (75, 757), (99, 999)] {
        assert_eq!(r.timesteps[i], t);
        assert_eq!(r.alphas_cumprod[i], s.alphas_cumprod[t]);
    }
    // And the respaced betas rebuild them.
    let mut acc = 1.0;
    for (b, a) in r.betas.iter().zip(&r.alphas_cumprod) {
        acc *= 1.0 - b;
        assert!((acc - a).abs() < 1e-12);
    }
}

#[test]
fn respacing_matches_timestep_map_100() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/reference/timestep_map_100.txt"
    );
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{path}: {e} (the reference data must be there)"));
    let want: Vec<usize> = text
        .split_whitespace()
        .map(|w| w.parse().unwrap())
        .collect();
    assert_eq!(want.len(), 100);
    assert_eq!(Schedule::ghop().respaced(100).timesteps, want);
}

/// The exact epsilon of Gaussian data x0 ~ N(mu, sigma^2) per element:
/// E[eps | x_t] = sqrt(1 - a) (x_t - sqrt(a) mu) / (a sigma^2 + 1 - a).
struct GaussianOracle {
    abar: Vec<f64>,
    mu: f64,
    sigma: f64,
}

impl Denoiser<f64> for GaussianOracle {
    fn eps(&self, x: &Tensor, t: &Tensor, shift: &f64) -> Result<Tensor> {
        let t = t.to_vec1::<u32>()?[0] as usize;
        let a = self.abar[t];
        let mu = self.mu + shift;
        let k = (1.0 - a).sqrt() / (a * self.sigma * self.sigma + 1.0 - a);
        x.affine(k, -k * a.sqrt() * mu)
    }
}

fn moments(x: &Tensor) -> (f64, f64) {
    let v = x.flatten_all().unwrap().to_vec1::<f64>().unwrap();
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (
        m,
        (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0)).sqrt(),
    )
}

/// DDIM (eta 0) with the exact epsilon of Gaussian data is an affine map of the
/// starting noise, x0 = g z + c, whose coefficients follow from the step formulas
/// (computed here in scalar f64, without the sampler): the samples must be exactly that
/// map of their noise. (With this schedule DDIM-100 returns 0.84 sigma and 1000 steps
/// 0.95 sigma: a property of the discretisation, not of the sampler.) Guidance by `w`
/// with a conditional shift `d` is the same map for mean mu + w d, on the guided
/// channels only.
#[test]
fn ddim_is_the_exact_map_for_gaussian_data_and_guidance() {
    let s = Schedule::ghop();
    let (mu, sigma) = (0.3, 0.15);
    let oracle = GaussianOracle {
        abar: s.alphas_cumprod.clone(),
        mu,
        sigma,
    };
    let r = s.respaced(SAMPLING_STEPS);
    let affine = |mu: f64| {
        let (mut g, mut c) = (1.0f64, 0.0f64);
        for i in (0..r.len()).rev() {
            let a = r.alphas_cumprod[i];
            let k = (1.0 - a).sqrt() / (a * sigma * sigma + 1.0 - a);
            let (gx0, cx0) = (
                (1.0 - (1.0 - a).sqrt() * k) / a.sqrt(),
                (1.0 - a).sqrt() * k * mu,
            );
            let (ge, ce) = (
                (1.0 - a.sqrt() * gx0) / (1.0 - a).sqrt(),
                -a.sqrt() * cx0 / (1.0 - a).sqrt(),
            );
            let ap = if i == 0 { 1.0 } else { r.alphas_cumprod[i - 1] };
            let (gn, cn) = (
                ap.sqrt() * gx0 + (1.0 - ap).sqrt() * ge,
                ap.sqrt() * cx0 + (1.0 - ap).sqrt() * ce,
            );
            g *= gn;
            c = gn * c + cn;
        }
        (g, c)
    };
    let noise = seeded_noise(&[1, 2, 32, 32], 7, DType::F64, &Device::Cpu).unwrap();
    let z = noise.flatten_all().unwrap().to_vec1::<f64>().unwrap();
    let x = ddim_sample(&oracle, &r, noise.clone(), &0.0, &0.0, 1.0, &Guided::All).unwrap();
    let (g, c) = affine(mu);
    assert!(
        (g / sigma - 0.843).abs() < 0.01,
        "DDIM-100 spread {}",
        g / sigma
    );
    for (xi, zi) in x
        .flatten_all()
        .unwrap()
        .to_vec1::<f64>()
        .unwrap()
        .iter()
        .zip(&z)
    {
        assert!((xi - (g * zi + c)).abs() < 1e-9, "{xi} vs {}", g * zi + c);
    }
    let (m, _) = moments(&x);
    assert!((m - mu).abs() < 0.01, "mean {m}");

    let x = ddim_sample(&oracle, &r, noise, &0.05, &0.0, 2.0, &Guided::First(1)).unwrap();
    let v = x.flatten_all().unwrap().to_vec1::<f64>().unwrap();
    let half = v.len() / 2;
    let ((g0, c0), (g1, c1)) = (affine(mu + 2.0 * 0.05), affine(mu + 0.05));
    for (k, (xi, zi)) in v.iter().zip(&z).enumerate() {
        let want = if k < half { g0 * zi + c0 } else { g1 * zi + c1 };
        // The conditional channel follows its own conditional epsilon: exact too, since
        // each channel's map depends only on its own epsilon.
        assert!((xi - want).abs() < 1e-9, "{k}: {xi} vs {want}");
    }
}

/// A point mass: the exact epsilon lands DDIM on the point.
#[test]
fn ddim_lands_on_a_point_mass() {
    struct Point(Vec<f64>);
    impl Denoiser<()> for Point {
        fn eps(&self, x: &Tensor, t: &Tensor, _: &()) -> Result<Tensor> {
            let a = self.0[t.to_vec1::<u32>()?[0] as usize];
            x.affine(1.0 / (1.0 - a).sqrt(), -a.sqrt() * 0.5 / (1.0 - a).sqrt())
        }
    }
    let s = Schedule::ghop();
    let r = s.respaced(SAMPLING_STEPS);
    let noise = seeded_noise(&[2, 3, 4], 1, DType::F64, &Device::Cpu).unwrap();
    let x = ddim_sample(
        &Point(s.alphas_cumprod.clone()),
        &r,
        noise,
        &(),
        &(),
        1.0,
        &Guided::All,
    )
    .unwrap();
    for v in x.flatten_all().unwrap().to_vec1::<f64>().unwrap() {
        assert!((v - 0.5).abs() < 1e-9, "{v}");
    }
}

#[test]
fn guidance_mixes_only_the_guided_channels() {
    let cond = Tensor::new(&[[[1.0f64], [1.0], [1.0]]], &Device::Cpu).unwrap();
    let uncond = Tensor::new(&[[[0.0f64], [0.0], [0.0]]], &Device::Cpu).unwrap();
    let g = guide(&cond, &uncond, 4.0, &Guided::First(2)).unwrap();
    assert_eq!(
        g.flatten_all().unwrap().to_vec1::<f64>().unwrap(),
        vec![4.0, 4.0, 1.0]
    );
    let g = guide(&cond, &uncond, 4.0, &Guided::All).unwrap();
    assert_eq!(
        g.flatten_all().unwrap().to_vec1::<f64>().unwrap(),
        vec![4.0, 4.0, 4.0]
    );
}

#[test]
fn seeded_noise_is_standard_normal_and_repeatable() {
    let a = seeded_noise(&[100, 100], 3, DType::F64, &Device::Cpu).unwrap();
    let b = seeded_noise(&[100, 100], 3, DType::F64, &Device::Cpu).unwrap();
    assert_eq!(a.to_vec2::<f64>().unwrap(), b.to_vec2::<f64>().unwrap());
    let (m, sd) = moments(&a);
    assert!(m.abs() < 0.03 && (sd - 1.0).abs() < 0.03, "{m} {sd}");
}
