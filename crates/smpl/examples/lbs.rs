//! Poses a body model and writes the mesh, printing the 24 joints as JSON — for checking
//! against outside tools (smplx):
//! `cargo run --release -p smpl --example lbs -- MODEL.npz POSE.json OUT.obj`
//! with POSE.json `{"betas":[…], "body_pose":[23×3 axis-angle], "global_orient":[3],
//! "transl":[3]}` (body_pose flat or as 23 triples). `MODEL.npz` may be `open` for the
//! built-in OpenBody.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use glam::DVec3;
use smpl::obj::write_obj;
use smpl::{BodyModel, BodyPose, open_body};

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseFile {
    #[serde(default)]
    betas: Vec<f64>,
    body_pose: serde_json::Value,
    #[serde(default)]
    global_orient: Option<[f64; 3]>,
    #[serde(default)]
    transl: Option<[f64; 3]>,
}

fn read_pose(path: &Path, joints: usize) -> anyhow::Result<BodyPose> {
    let text = std::fs::read_to_string(path).with_context(|| path.display().to_string())?;
    let p: PoseFile = serde_json::from_str(&text).with_context(|| path.display().to_string())?;
    let flat: Vec<f64> = match &p.body_pose {
        serde_json::Value::Array(items) => items
            .iter()
            .flat_map(|v| match v {
                serde_json::Value::Array(inner) => {
                    inner.iter().map(serde_json::Value::as_f64).collect()
                }
                other => vec![other.as_f64()],
            })
            .collect::<Option<Vec<f64>>>()
            .with_context(|| format!("{}: body_pose must hold numbers", path.display()))?,
        _ => bail!("{}: body_pose must be an array", path.display()),
    };
    if flat.len() != 3 * (joints - 1) {
        bail!(
            "{}: body_pose has {} numbers, the model needs {} ({} joints × 3)",
            path.display(),
            flat.len(),
            3 * (joints - 1),
            joints - 1
        );
    }
    let v = |a: Option<[f64; 3]>| a.map_or(DVec3::ZERO, DVec3::from_array);
    Ok(BodyPose {
        betas: p.betas,
        body_pose: flat
            .chunks(3)
            .map(|c| DVec3::new(c[0], c[1], c[2]))
            .collect(),
        global_orient: v(p.global_orient),
        transl: v(p.transl),
    })
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [model, pose, out] = &args[..] else {
        bail!("usage: lbs MODEL.npz|open POSE.json OUT.obj");
    };
    let model = if model == "open" {
        open_body()
    } else {
        BodyModel::load_npz(Path::new(model))?
    };
    let pose = read_pose(Path::new(pose), model.n_joints())?;
    let posed = model.pose(&pose)?;
    write_obj(&PathBuf::from(out), &posed.vertices, &model.faces)?;
    let joints: Vec<[f64; 3]> = posed.joints.iter().map(|j| j.to_array()).collect();
    println!("{}", serde_json::json!({ "joints": joints }));
    Ok(())
}
