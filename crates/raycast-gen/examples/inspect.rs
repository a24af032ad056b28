use raycast_gen::human::*;
fn main() {
    let m = HumanModel::default_human().unwrap();
    let s = body::BodySampler::new(&m);
    let shaped = shape::apply(&m, &Phenotype::default().target_weights(&m));
    for deg in [-35f32, 35.0, 60.0] {
        for axis in 0..3 {
            let mut legs = Pose::rest(&m);
            let mut e = glam::Vec3::ZERO;
            e[axis] = deg.to_radians();
            legs.euler[m.joint_index("thigh_l").unwrap()] = e;
            let posed = skeleton::forward(&m, &shaped, &legs);
            let knee = posed.joint_heads()[m.joint_index("calf_l").unwrap()];
            println!(
                "axis {axis} {deg}: knee {knee:?} collide {:?}",
                s.check(&shaped, &legs).err()
            );
        }
    }
}
