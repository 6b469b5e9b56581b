//! The contact law's constants and f(x) against docs/model.md

use grainsweep::engine::contact_law::{
    cylinder_f, damping_beta, effective_shear_modulus, effective_youngs_modulus, ContactLaw,
    Material, PairGeometry, PairParams,
};
use std::f64::consts::PI;

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-300)
}

#[test]
fn fit_at_tabulated_points() {
    // Values computed by hand from p1..q2 of docs/model.md
    let table = [
        (0.0, 0.003324 / 0.03159),
        (
            0.01,
            (0.9117e-4 + 0.2722e-2 + 0.003324) / (1e-4 + 0.01524 + 0.03159),
        ),
        (
            0.05,
            (0.9117 * 0.0025 + 0.2722 * 0.05 + 0.003324) / (0.0025 + 1.524 * 0.05 + 0.03159),
        ),
        (
            0.2,
            (0.9117 * 0.04 + 0.2722 * 0.2 + 0.003324) / (0.04 + 1.524 * 0.2 + 0.03159),
        ),
    ];
    for (x, f) in table {
        assert!(
            close(cylinder_f(x), f, 1e-14),
            "f({x}) = {} vs {f}",
            cylinder_f(x)
        );
    }
    // f(0) = 0.10522..., f(0.2) = 0.25036...: κ_n grows 2.4-fold over the fit range.
    assert!(close(cylinder_f(0.0), 0.105223, 1e-5));
    assert!(close(cylinder_f(0.2), 0.250357, 1e-5));
}

#[test]
fn effective_moduli_of_two_grains() {
    let g = Material::POLYURETHANE;
    let e_c = effective_youngs_modulus(&g, &g);
    let g_c = effective_shear_modulus(&g, &g);
    // E_c = E / (2 (1 − ν²)) = 4.14e6 / 1.5; G_c = E / (4 (2 − ν)(1 + ν)) = E / 9.
    assert!(close(e_c, 4.14e6 / 1.5, 1e-14));
    assert!(close(g_c, 4.14e6 / 9.0, 1e-14));
    let geometry = PairGeometry {
        radius: 1e-3,
        mass: 2.5e-5,
        thickness: 3.2e-3,
        youngs: e_c,
        shear: g_c,
        friction: 1.2,
        restitution: 0.3,
    };
    for law in ContactLaw::ALL {
        let p = PairParams::new(law, &geometry);
        // κ_t / κ_n = 6 G_c / E_c = 1 exactly for ν = 0.5.
        assert!(close(p.tangential_ratio, 1.0, 1e-14), "{law}");
    }
}

#[test]
fn normal_stiffness_of_each_law() {
    let g = Material::POLYURETHANE;
    let e_c = effective_youngs_modulus(&g, &g);
    let geometry = PairGeometry {
        radius: 1e-3,
        mass: 2.5e-5,
        thickness: 3.2e-3,
        youngs: e_c,
        shear: effective_shear_modulus(&g, &g),
        friction: 1.2,
        restitution: 0.3,
    };
    let overlap = 1e-4;
    let x = overlap * 1e-3 / (2.0 * 3.2e-3 * 3.2e-3);
    let cyl = PairParams::new(ContactLaw::Cylinder, &geometry).normal_stiffness(overlap);
    assert!(close(cyl, PI * e_c * 3.2e-3 * cylinder_f(x), 1e-14));
    let hooke = PairParams::new(ContactLaw::Hooke, &geometry).normal_stiffness(overlap);
    assert!(close(hooke, PI * e_c * 3.2e-3 * cylinder_f(0.0), 1e-14));
    let hertz = PairParams::new(ContactLaw::Hertz, &geometry).normal_stiffness(overlap);
    assert!(close(
        hertz,
        4.0 / 3.0 * e_c * (1e-3 * overlap).sqrt(),
        1e-14
    ));
    // κ_n of two grains at small overlap: π × 2.76e6 Pa × 3.2 mm × 0.1052 = 2920 N/m.
    assert!(close(hooke, 2919.6, 1e-3), "{hooke}");
}

#[test]
fn damping_is_zero_for_elastic_contacts_and_grows_as_e_falls() {
    assert_eq!(damping_beta(1.0), 0.0);
    let b03 = damping_beta(0.3);
    let b07 = damping_beta(0.7);
    assert!(b03 < b07 && b07 < 0.0);
    // β(0.3) = ln 0.3 / sqrt(ln² 0.3 + π²) = −0.35786...
    assert!(close(b03, -0.357_857, 1e-5), "{b03}");
}
