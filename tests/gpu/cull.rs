//! Hidden-voxel culling: a sphere inside a closed double-walled box loses most of its voxels, and
//! no beam from outside the grid can tell.

use crate::common::{box_mesh, merge, sphere};
use crate::pyramid::gpu_pyramid;
use hitex::model::composite::Model;
use hitex::report::beams::{predict, Beam};
use hitex::texture::grid::{Grid, GridMesh};
use hitex::texture::pyramid::{LevelIndex, Pyramid};

/// A sphere inside a closed double-walled box, on a 64³ unit grid.
pub fn boxed_sphere() -> GridMesh {
    let scene = merge(&[
        box_mesh([4.3, 4.3, 4.3], [59.7, 59.7, 59.7]),
        box_mesh([8.3, 8.3, 8.3], [55.7, 55.7, 55.7]),
        sphere([32.0, 32.0, 32.0], 20.0, 64, 32),
    ]);
    GridMesh::new(&scene, Grid::explicit([0.0; 3], 1.0, [64; 3]).unwrap()).unwrap()
}

/// Transmittance of every full-length axis beam entering from outside, both ways, every level.
fn outside_beams(p: &Pyramid) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    for (k, l) in p.levels.iter().enumerate() {
        let idx = LevelIndex::new(l);
        let d = l.grid().dims.map(|x| x as i64);
        for axis in 0..3 {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            for a in 0..d[u] {
                for b in 0..d[v] {
                    for dir in [1i64, -1] {
                        let mut start = [0i64; 3];
                        start[u] = a;
                        start[v] = b;
                        start[axis] = if dir > 0 { 0 } else { d[axis] - 1 };
                        let beam = Beam {
                            level: k as u32,
                            axis,
                            dir,
                            start,
                            length: d[axis] as u32,
                        };
                        out.push((
                            predict(&idx, &beam, Model::Correlated),
                            predict(&idx, &beam, Model::Exponential),
                        ));
                    }
                }
            }
        }
    }
    out
}

#[test]
fn culling_a_boxed_sphere_changes_no_beam_from_outside() {
    let full = gpu_pyramid(&boxed_sphere());
    let mut culled = full.clone();
    let per_level = hitex::build::cull::cull(&mut culled).unwrap();
    assert_eq!(per_level, hitex::build::cull::culled_per_level(&culled));
    for (k, (l, c)) in full.levels.iter().zip(&per_level).enumerate() {
        eprintln!(
            "level {k}: {} voxels, {c} culled ({:.1}%)",
            l.voxels(),
            100.0 * *c as f64 / l.voxels().max(1) as f64
        );
    }
    let l0 = full.levels[0].voxels() as f64;
    assert!(
        per_level[0] as f64 >= 0.5 * l0,
        "culled only {} of {l0} level-0 voxels",
        per_level[0]
    );
    assert!(culled.culled && culled.levels[0].voxels() < full.levels[0].voxels());
    // Occupancy is untouched: empty-space skipping sees the same pyramid.
    for (a, b) in full.levels.iter().zip(&culled.levels) {
        assert_eq!(a.pool, b.pool);
    }
    let (before, after) = (outside_beams(&full), outside_beams(&culled));
    assert_eq!(before.len(), after.len());
    for (i, (x, y)) in before.iter().zip(&after).enumerate() {
        assert!(
            x.0 == y.0 && x.1 == y.1,
            "beam {i}: {x:?} before culling, {y:?} after"
        );
    }
    eprintln!(
        "{} beams from outside identical with and without culling",
        before.len()
    );
    // A culled pyramid round-trips through .htex and says it is culled.
    let q = hitex::texture::htex::decode("c.htex", &hitex::texture::htex::encode(&culled)).unwrap();
    assert_eq!(q, culled);
    assert!(
        hitex::build::cull::cull(&mut culled).is_err(),
        "culling twice is refused"
    );
}
