//! Fabric tensor, Z, ρ and rattlers on hand-built contact sets.

use crate::common::{open_config, world};
use grainsweep::engine::contact_law::ContactLaw;
use grainsweep::engine::observe::network_stats;

#[test]
fn a_chain_has_one_nonrattler_with_full_anisotropy() {
    // 0 — 1 — 2 along x: only the middle grain has two contacts.
    let contacts = [(0, 1, 1.0, 0.0), (1, 2, 1.0, 0.0)];
    let s = network_stats(3, &contacts, |_| true);
    assert_eq!((s.nonrattlers, s.rattlers), (1, 2));
    assert!(
        (s.z - 2.0).abs() < 1e-15 && (s.rho - 2.0).abs() < 1e-15,
        "{s:?}"
    );
}

#[test]
fn a_square_of_four_is_isotropic_with_two_contacts_each() {
    let contacts = [
        (0, 1, 1.0, 0.0),
        (2, 3, 1.0, 0.0),
        (0, 2, 0.0, 1.0),
        (1, 3, 0.0, -1.0),
    ];
    let s = network_stats(5, &contacts, |_| true);
    assert_eq!((s.nonrattlers, s.rattlers), (4, 1));
    assert!((s.z - 2.0).abs() < 1e-15 && s.rho.abs() < 1e-15, "{s:?}");
    // Restricted to grains 0 and 1.
    let part = network_stats(5, &contacts, |i| i < 2);
    assert_eq!((part.nonrattlers, part.rattlers), (2, 0));
}

#[test]
fn a_hexagonal_cluster_from_real_positions() {
    // A centre grain and six neighbours at 60°, all touching with a tiny
    // overlap: the centre has 6 contacts, each outer grain 3 (centre and
    // two ring neighbours). Z = 24/7, and six directions 60° apart are isotropic.
    let config = open_config(0.1, 7, 0, ContactLaw::Cylinder);
    let d = config.scene.small_diameter * (1.0 - 1e-9);
    let (cx, cy) = (0.01, 0.01);
    let mut centres = vec![(cx, cy, 0u8)];
    for k in 0..6 {
        let a = std::f64::consts::PI / 3.0 * k as f64;
        centres.push((cx + d * a.cos(), cy + d * a.sin(), 0));
    }
    let w = world(config, &centres);
    // The ROI of this cell (0.4 of its side) holds the whole cluster.
    let (cell, roi) = w.network();
    for s in [cell, roi] {
        assert_eq!((s.nonrattlers, s.rattlers), (7, 0));
        assert!((s.z - 24.0 / 7.0).abs() < 1e-12, "{s:?}");
        assert!(s.rho.abs() < 1e-12, "{s:?}");
    }
}
