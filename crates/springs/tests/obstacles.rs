//! Many obstacles: the octree path gives bit-identical results to the plain loop (the oracle),
//! and no particle ends inside an obstacle.

use vsim_math::{Real, Sphere, SplitMix64, Vec3};
use vsim_springs::{
    ClothBuilder, Cuboid, DEFAULT_OBSTACLE_OCTREE_THRESHOLD, Integrator, Obstacle, Particle,
    REPORT_H, SpringSystem, SystemConfig, max_penetration,
};

/// The bounding sphere of an obstacle (for the separation test of the generator).
fn bounds(o: &Obstacle) -> Sphere {
    match *o {
        Obstacle::Cuboid(c) => c.bounding_sphere(),
        Obstacle::Sphere { sphere, .. } => sphere,
        Obstacle::Plane { .. } => unreachable!(),
    }
}

/// `count` small cuboids and spheres (alternating) under the report's cloth
/// (`x in [0, 2]`, `z in [0, 4]`, `y = 5`), centres at `y in [4.4, 4.8]`. With `gap > 0` no two
/// bounding spheres come closer than `gap` (obstacles do not touch); with `gap < 0` they may
/// overlap.
fn field(count: usize, gap: Real, seed: u64) -> Vec<Obstacle> {
    let mut rng = SplitMix64::new(seed);
    let mut out: Vec<Obstacle> = Vec::with_capacity(count);
    while out.len() < count {
        let c = rng.uniform_vec(Vec3::new(-0.1, 4.4, -0.1), Vec3::new(2.1, 4.8, 4.1));
        let friction = rng.uniform(0.0, 0.8);
        let o = if out.len() % 2 == 0 {
            let h = rng.uniform_vec(Vec3::splat(0.03), Vec3::splat(0.08));
            Obstacle::Cuboid(Cuboid::new(c, h, friction))
        } else {
            Obstacle::Sphere {
                sphere: Sphere::new(c, rng.uniform(0.03, 0.08)),
                friction,
            }
        };
        let s = bounds(&o);
        if gap < 0.0
            || out.iter().all(|q| {
                let t = bounds(q);
                (s.centre - t.centre).length() > s.radius + t.radius + gap
            })
        {
            out.push(o);
        }
    }
    out
}

/// The report's cloth over `obstacles`, with a plane `y = 4.2` inserted at index `plane_at`
/// (below every obstacle: the cloth drapes through the gaps onto it).
fn cloth(
    obstacles: &[Obstacle],
    plane_at: usize,
    integrator: Integrator,
    threshold: usize,
) -> SpringSystem {
    let mut all = obstacles.to_vec();
    all.insert(plane_at, Obstacle::ground(4.2, 0.3));
    let mut b = ClothBuilder::report().integrator(integrator);
    b.config.obstacle_octree_threshold = threshold;
    b.obstacles = all;
    b.build().unwrap()
}

fn bits(v: &[Vec3]) -> Vec<[u64; 3]> {
    v.iter()
        .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
        .collect()
}

/// Steps the octree system and the plain-loop system side by side and asserts that every
/// position, velocity and contact count agrees bit for bit; returns the total contacts.
fn run_side_by_side(mut tree: SpringSystem, mut plain: SpringSystem, steps: usize) -> u64 {
    assert!(tree.uses_obstacle_octree());
    assert!(!plain.uses_obstacle_octree());
    let mut contacts = 0u64;
    for n in 0..steps {
        let a = tree.step(REPORT_H).unwrap();
        let b = plain.step(REPORT_H).unwrap();
        assert_eq!(a, b, "step {n}");
        assert_eq!(bits(tree.positions()), bits(plain.positions()), "step {n}");
        assert_eq!(
            bits(tree.velocities()),
            bits(plain.velocities()),
            "step {n}"
        );
        contacts += u64::from(a.contacts);
    }
    contacts
}

#[test]
fn cloth_on_200_obstacles_octree_is_bit_identical_to_plain_loop_and_nothing_penetrates() {
    let obstacles = field(200, 0.01, 3);
    // 1500 steps (25 s): the cloth reaches the field at about 6 s and drapes over it.
    let steps = 1500;
    let mut tree = cloth(&obstacles, 77, Integrator::SymplecticEuler, 0);
    let plain = cloth(&obstacles, 77, Integrator::SymplecticEuler, usize::MAX);
    let default = cloth(
        &obstacles,
        77,
        Integrator::SymplecticEuler,
        DEFAULT_OBSTACLE_OCTREE_THRESHOLD,
    );
    assert!(default.uses_obstacle_octree());
    let contacts = run_side_by_side(tree.clone(), plain, steps);
    assert!(
        contacts > 10_000,
        "the cloth must rest on the field: {contacts} contacts"
    );
    // Which obstacles were touched: many distinct cuboids and spheres, not just the plane.
    for _ in 0..steps {
        tree.step(REPORT_H).unwrap();
    }
    let touched = tree
        .obstacles()
        .iter()
        .filter(|o| !matches!(o, Obstacle::Plane { .. }))
        .filter(|o| {
            let s = bounds(o);
            tree.positions().iter().any(|p| {
                (o.depth(*p) == 0.0) && (*p - s.centre).length() <= s.radius * (1.0 + 1e-12)
            })
        })
        .count();
    assert!(touched >= 20, "only {touched} obstacles carry the cloth");
    // Obstacles do not touch each other, so a projection onto one surface is outside all
    // others: the only penetration left is the rounding of a sphere's surface point
    // `c + r n` (|.| = r within a few ulps).
    let worst = max_penetration(&tree);
    assert!(worst <= 1e-14, "penetration {worst}");
}

#[test]
fn implicit_cloth_on_obstacles_octree_is_bit_identical_to_plain_loop() {
    let obstacles = field(200, 0.01, 5);
    let tree = cloth(&obstacles, 0, Integrator::ImplicitEuler, 0);
    let plain = cloth(&obstacles, 0, Integrator::ImplicitEuler, usize::MAX);
    let contacts = run_side_by_side(tree, plain, 700);
    assert!(contacts > 1000, "{contacts} contacts");
}

#[test]
fn overlapping_obstacles_octree_is_bit_identical_to_plain_loop() {
    // Overlapping obstacles: particles get pushed out of one obstacle into another that was
    // not a candidate at their starting position (the re-query rule).
    let obstacles = field(300, -1.0, 9);
    let tree = cloth(&obstacles, 150, Integrator::SymplecticEuler, 0);
    let plain = cloth(&obstacles, 150, Integrator::SymplecticEuler, usize::MAX);
    let contacts = run_side_by_side(tree, plain, 1200);
    assert!(contacts > 10_000, "{contacts} contacts");
}

fn single_particle(position: Vec3, obstacles: &[Obstacle], threshold: usize) -> SpringSystem {
    let config = SystemConfig {
        gravity: Vec3::ZERO,
        damping: 0.0,
        obstacle_octree_threshold: threshold,
        ..SystemConfig::default()
    };
    let particles = [
        Particle {
            velocity: Vec3::new(-1.0, 0.0, 0.0),
            ..Particle::new(position, 1.0)
        },
        Particle::pinned(position, 1.0),
    ];
    let mut sys = SpringSystem::new(&particles, &[], config).unwrap();
    sys.add_obstacles(obstacles).unwrap();
    sys
}

#[test]
fn a_push_into_an_obstacle_that_was_no_candidate_is_resolved_as_by_the_plain_loop() {
    // Sphere 0 pushes the particle from x = 0.9 - h out to its surface x = 1, inside cuboid 1,
    // whose bounding sphere (radius 0.066 around x = 1.05) does not contain x = 0.9. The plain
    // loop then projects it onto the cuboid's nearest face, x = 0.99.
    let obstacles = [
        Obstacle::Sphere {
            sphere: Sphere::new(Vec3::ZERO, 1.0),
            friction: 0.0,
        },
        Obstacle::Cuboid(Cuboid::new(
            Vec3::new(1.05, 0.0, 0.0),
            Vec3::new(0.06, 0.02, 0.02),
            0.0,
        )),
    ];
    let start = Vec3::new(0.9, 0.0, 0.0);
    let mut tree = single_particle(start, &obstacles, 0);
    let mut plain = single_particle(start, &obstacles, usize::MAX);
    assert!(tree.uses_obstacle_octree() && !plain.uses_obstacle_octree());
    let a = tree.step(1e-3).unwrap();
    let b = plain.step(1e-3).unwrap();
    assert_eq!(a.contacts, 2);
    assert_eq!(a, b);
    assert_eq!(tree.positions()[0], Vec3::new(0.99, 0.0, 0.0));
    assert_eq!(bits(tree.positions()), bits(plain.positions()));
    assert_eq!(bits(tree.velocities()), bits(plain.velocities()));
    // Inelastic: the inward normal velocity is gone; the pinned particle never moved.
    assert_eq!(tree.velocities()[0], Vec3::ZERO);
    assert_eq!(tree.positions()[1], start);
}

#[test]
fn positions_the_tree_cannot_index_fall_back_to_the_plain_loop() {
    // A particle beyond the octree's 1e150 coordinate range, inside a sphere there (which the
    // tree cannot index either), among ordinary obstacles.
    let far = Vec3::new(2e150, 0.0, 0.0);
    let mut obstacles = field(40, 0.01, 1);
    obstacles.push(Obstacle::Sphere {
        sphere: Sphere::new(far + Vec3::new(0.0, 0.0, 1e140), 1e141),
        friction: 0.0,
    });
    let mut tree = single_particle(far, &obstacles, 0);
    let mut plain = single_particle(far, &obstacles, usize::MAX);
    let a = tree.step(1e-3).unwrap();
    let b = plain.step(1e-3).unwrap();
    assert_eq!(a.contacts, 1);
    assert_eq!(a, b);
    assert_eq!(bits(tree.positions()), bits(plain.positions()));
    assert_eq!(bits(tree.velocities()), bits(plain.velocities()));
}

#[test]
fn the_octree_is_used_above_the_threshold_of_bounded_obstacles_only() {
    let obstacles = field(10, 0.01, 2);
    let mut sys = single_particle(Vec3::ZERO, &obstacles, 10);
    assert!(
        !sys.uses_obstacle_octree(),
        "10 bounded obstacles, threshold 10"
    );
    sys.add_obstacle(Obstacle::ground(0.0, 0.0)).unwrap();
    assert!(!sys.uses_obstacle_octree(), "planes do not count");
    sys.add_obstacle(obstacles[0]).unwrap();
    assert!(sys.uses_obstacle_octree(), "11 bounded obstacles");
    sys.set_obstacle_octree_threshold(11);
    assert!(!sys.uses_obstacle_octree());
    assert_eq!(sys.config().obstacle_octree_threshold, 11);
    // A bad obstacle in a batch adds nothing.
    let bad = Obstacle::Sphere {
        sphere: Sphere::new(Vec3::ZERO, -1.0),
        friction: 0.0,
    };
    assert!(sys.add_obstacles(&[obstacles[1], bad]).is_err());
    assert_eq!(sys.obstacles().len(), 12);
}
