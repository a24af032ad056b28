use rand::SeedableRng;
use raycast_gen::human::*;
fn main() {
    let m = HumanModel::default_human().unwrap();
    let s = body::BodySampler::new(&m);
    let shaped = shape::apply(&m, &Phenotype::default().target_weights(&m));
    println!("rest: {:?}", s.check(&shaped, &Pose::rest(&m)).err());
    println!(
        "tpose: {:?}",
        s.check(&shaped, &Pose::t_pose(&m).unwrap()).err()
    );
    let mut bad = Pose::rest(&m);
    bad.euler[m.joint_index("upperarm_l").unwrap()] =
        glam::Vec3::new(0.0, 0.0, (-60f32).to_radians());
    println!("arm in: {:?}", s.check(&shaped, &bad).err());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let t = std::time::Instant::now();
    let mut tries = 0;
    let n = 200;
    let mut st = vec![];
    for i in 0..n {
        let b = s.sample(&mut rng, i).unwrap();
        tries += b.tries;
        st.push((
            b.phenotype.age,
            shape::stature(&shape::apply(&m, &b.phenotype.target_weights(&m)).positions),
        ));
    }
    println!(
        "{} bodies, {} tries, rejection {:.1}%, {:.2} ms/body",
        n,
        tries,
        100.0 * (tries - n as usize) as f64 / tries as f64,
        t.elapsed().as_secs_f64() * 1e3 / n as f64
    );
    let kids: Vec<f32> = st.iter().filter(|x| x.0 < 0.5).map(|x| x.1).collect();
    let ad: Vec<f32> = st.iter().filter(|x| x.0 >= 0.5).map(|x| x.1).collect();
    println!(
        "kids {:?}..{:?} adults {:?}..{:?}",
        kids.iter().cloned().fold(9.0, f32::min),
        kids.iter().cloned().fold(0.0, f32::max),
        ad.iter().cloned().fold(9.0, f32::min),
        ad.iter().cloned().fold(0.0, f32::max)
    );
}
