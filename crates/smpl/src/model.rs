//! The body model: template mesh, blend shapes, joint regressor, skinning weights and
//! kinematic tree — SMPL's parameterisation, from an SMPL `.npz` or built procedurally.

use std::collections::BTreeMap;
use std::path::Path;

use glam::DVec3;

use crate::npy::{Array, read_npz, write_npz};
use crate::{Error, Result};

/// SMPL's 24 joint names, in model order (index 0 is the root, the pelvis).
pub const SMPL_JOINT_NAMES: [&str; 24] = [
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hand",
    "right_hand",
];

/// SMPL's kinematic tree: the parent of each joint (the root has none).
pub const SMPL_PARENTS: [Option<usize>; 24] = [
    None,
    Some(0),
    Some(0),
    Some(0),
    Some(1),
    Some(2),
    Some(3),
    Some(4),
    Some(5),
    Some(6),
    Some(7),
    Some(8),
    Some(9),
    Some(9),
    Some(9),
    Some(12),
    Some(13),
    Some(14),
    Some(16),
    Some(17),
    Some(18),
    Some(19),
    Some(20),
    Some(21),
];

/// An articulated body model in SMPL's parameterisation.
///
/// Dimensions: V vertices, J joints, B shape coefficients, P = 9 (J − 1) pose blend-shape
/// coefficients (the entries of R_j − I of the non-root joints).
#[derive(Clone, Debug, PartialEq)]
pub struct BodyModel {
    /// Rest-pose vertices at mean shape (metres).
    pub template: Vec<DVec3>,
    /// Shape blend shapes, C order [V, 3, B].
    pub shape_dirs: Vec<f64>,
    /// Number of shape coefficients B.
    pub n_betas: usize,
    /// Pose blend shapes, C order [V, 3, P]; empty for a model without them (skinning then
    /// skips them rather than adding V × 3 × P zeros per pose).
    pub pose_dirs: Vec<f64>,
    /// Joint regressor rows: for each joint, its (vertex, weight) non-zeros.
    pub joint_regressor: Vec<Vec<(u32, f64)>>,
    /// Skinning weights: for each vertex, its (joint, weight) non-zeros.
    pub weights: Vec<Vec<(u32, f64)>>,
    /// Parent of each joint; exactly one root, parents before children.
    pub parents: Vec<Option<usize>>,
    /// Triangles (vertex indices, counter-clockwise seen from outside).
    pub faces: Vec<[u32; 3]>,
}

fn sparse_rows(data: &[f64], rows: usize, cols: usize) -> Vec<Vec<(u32, f64)>> {
    (0..rows)
        .map(|r| {
            (0..cols)
                .filter_map(|c| {
                    let v = data[r * cols + c];
                    (v != 0.0).then_some((c as u32, v))
                })
                .collect()
        })
        .collect()
}

impl BodyModel {
    /// Vertex count V.
    pub fn n_vertices(&self) -> usize {
        self.template.len()
    }

    /// Joint count J.
    pub fn n_joints(&self) -> usize {
        self.parents.len()
    }

    /// Checks every dimension and index; models built in code should call it too.
    ///
    /// # Errors
    /// The first inconsistency found, described.
    pub fn validate(&self) -> Result<()> {
        let (v, j) = (self.n_vertices(), self.n_joints());
        let bad = |m: String| Err(Error::Invalid(m));
        if v == 0 || j == 0 {
            return bad("empty model".into());
        }
        if self.shape_dirs.len() != v * 3 * self.n_betas {
            return bad(format!(
                "shape_dirs has {} values, expected {v}×3×{}",
                self.shape_dirs.len(),
                self.n_betas
            ));
        }
        if !self.pose_dirs.is_empty() && self.pose_dirs.len() != v * 3 * 9 * (j - 1) {
            return bad(format!(
                "pose_dirs has {} values, expected {v}×3×{}",
                self.pose_dirs.len(),
                9 * (j - 1)
            ));
        }
        if self.joint_regressor.len() != j || self.weights.len() != v {
            return bad("joint regressor or weights of the wrong size".into());
        }
        let roots = self.parents.iter().filter(|p| p.is_none()).count();
        if roots != 1 || self.parents[0].is_some() {
            return bad("the tree needs exactly one root, at joint 0".into());
        }
        if let Some(k) = (1..j).find(|&k| self.parents[k].is_none_or(|p| p >= k)) {
            return bad(format!("joint {k}'s parent must come before it"));
        }
        if self
            .weights
            .iter()
            .any(|w| w.iter().any(|(k, _)| *k as usize >= j))
            || self
                .joint_regressor
                .iter()
                .any(|r| r.iter().any(|(i, _)| *i as usize >= v))
            || self
                .faces
                .iter()
                .any(|f| f.iter().any(|i| *i as usize >= v))
        {
            return bad("an index is out of range".into());
        }
        if let Some(i) = self.weights.iter().position(|w| {
            let s: f64 = w.iter().map(|p| p.1).sum();
            (s - 1.0).abs() > 1e-3
        }) {
            return bad(format!("skinning weights of vertex {i} do not sum to 1"));
        }
        let finite = self.template.iter().all(|p| p.is_finite())
            && self.shape_dirs.iter().all(|x| x.is_finite())
            && self.pose_dirs.iter().all(|x| x.is_finite());
        if !finite {
            return bad("non-finite values".into());
        }
        Ok(())
    }

    /// Loads an SMPL model converted to `.npz` (`models/convert_smpl_pkl.py`): arrays
    /// `v_template` [V,3], `shapedirs` [V,3,B], `posedirs` [V,3,9(J−1)], `J_regressor` [J,V],
    /// `weights` [V,J], `kintree_table` [2,J] (row 0 = parents, root's any value) and
    /// `f` [F,3]. SMPL v1.0 (B = 10) and v1.1 (B = 300), any gender, load the same way.
    ///
    /// # Errors
    /// A missing or unreadable file, a missing array, or inconsistent dimensions — naming the
    /// file and the array.
    pub fn load_npz(path: &Path) -> Result<Self> {
        let arrays = read_npz(path)?;
        let fmt = |message: String| Error::Format {
            path: path.to_path_buf(),
            message,
        };
        let get = |name: &str, dims: usize| -> Result<&Array> {
            let a = arrays
                .get(name)
                .ok_or_else(|| fmt(format!("array {name:?} is missing")))?;
            if a.shape.len() != dims {
                return Err(fmt(format!(
                    "array {name:?} has shape {:?}, expected {dims} dimensions",
                    a.shape
                )));
            }
            Ok(a)
        };
        let vt = get("v_template", 2)?;
        let v = vt.shape[0];
        let kt = get("kintree_table", 2)?;
        let j = kt.shape[1];
        let sd = get("shapedirs", 3)?;
        let pd = get("posedirs", 3)?;
        let jr = get("J_regressor", 2)?;
        let w = get("weights", 2)?;
        let f = get("f", 2)?;
        let expect = |name: &str, a: &Array, shape: &[usize]| -> Result<()> {
            if a.shape != shape {
                return Err(fmt(format!(
                    "array {name:?} has shape {:?}, expected {shape:?}",
                    a.shape
                )));
            }
            Ok(())
        };
        expect("v_template", vt, &[v, 3])?;
        expect("kintree_table", kt, &[2, j])?;
        expect("shapedirs", sd, &[v, 3, sd.shape[2]])?;
        expect("posedirs", pd, &[v, 3, 9 * (j.max(1) - 1)])?;
        expect("J_regressor", jr, &[j, v])?;
        expect("weights", w, &[v, j])?;
        expect("f", f, &[f.shape[0], 3])?;
        let parents = (0..j)
            .map(|k| {
                let p = kt.data[k];
                // The root's parent is stored as −1 or as 2³² − 1.
                (k > 0 && p >= 0.0 && (p as usize) < j).then_some(p as usize)
            })
            .collect();
        let model = Self {
            template: vt
                .data
                .chunks(3)
                .map(|c| DVec3::new(c[0], c[1], c[2]))
                .collect(),
            shape_dirs: sd.data.clone(),
            n_betas: sd.shape[2],
            pose_dirs: pd.data.clone(),
            joint_regressor: sparse_rows(&jr.data, j, v),
            weights: sparse_rows(&w.data, v, j),
            parents,
            faces: f
                .data
                .chunks(3)
                .map(|c| [c[0] as u32, c[1] as u32, c[2] as u32])
                .collect(),
        };
        model.validate().map_err(|e| fmt(e.to_string()))?;
        Ok(model)
    }

    /// The pose blend shapes, zeros when the model has none (SMPL files always hold them).
    fn pose_dirs_or_zeros(&self) -> Vec<f64> {
        if self.pose_dirs.is_empty() {
            vec![0.0; self.n_vertices() * 3 * 9 * (self.n_joints() - 1)]
        } else {
            self.pose_dirs.clone()
        }
    }

    /// Writes the model in the `.npz` layout [`BodyModel::load_npz`] reads.
    ///
    /// # Errors
    /// An I/O error naming the file.
    pub fn save_npz(&self, path: &Path) -> Result<()> {
        let (v, j, b) = (self.n_vertices(), self.n_joints(), self.n_betas);
        let dense = |rows: &[Vec<(u32, f64)>], cols: usize| {
            let mut d = vec![0.0; rows.len() * cols];
            for (r, row) in rows.iter().enumerate() {
                for (c, x) in row {
                    d[r * cols + *c as usize] = *x;
                }
            }
            d
        };
        let mut kintree = vec![0.0; 2 * j];
        for (k, p) in self.parents.iter().enumerate() {
            kintree[k] = p.map_or(-1.0, |p| p as f64);
            kintree[j + k] = k as f64;
        }
        let arrays: BTreeMap<String, Array> = [
            (
                "v_template",
                vec![v, 3],
                self.template.iter().flat_map(|p| p.to_array()).collect(),
            ),
            ("shapedirs", vec![v, 3, b], self.shape_dirs.clone()),
            (
                "posedirs",
                vec![v, 3, 9 * (j - 1)],
                self.pose_dirs_or_zeros(),
            ),
            ("J_regressor", vec![j, v], dense(&self.joint_regressor, v)),
            ("weights", vec![v, j], dense(&self.weights, j)),
            ("kintree_table", vec![2, j], kintree),
            (
                "f",
                vec![self.faces.len(), 3],
                self.faces.iter().flat_map(|f| f.map(f64::from)).collect(),
            ),
        ]
        .into_iter()
        .map(|(n, s, d)| Ok((n.to_string(), Array::new(s, d)?)))
        .collect::<Result<_>>()?;
        write_npz(path, &arrays, &["kintree_table", "f"])
    }
}
