//! The integration domain: the mask minus pixels whose normal is unusable
//! (non-finite, zero, or grazing when asked) and pixels left isolated.

use relief_geom::{Mask, NormalMap, Projection};

use crate::{BiniError, BiniParams, Excluded, MIN_NORMAL_LENGTH};

/// The integration domain: mask minus unusable normals and isolated pixels.
pub(crate) fn domain(
    normals: &NormalMap,
    mask: &Mask,
    projection: &Projection,
    params: &BiniParams,
) -> Result<(Mask, Excluded, usize), BiniError> {
    if mask.count() == 0 {
        return Err(BiniError::EmptyMask);
    }
    let (w, h) = normals.size();
    let mut ex = Excluded::default();
    let mut grazing_kept = 0;
    let mut dom = mask.clone();
    for row in 0..h {
        for col in 0..w {
            let i = row * w + col;
            if !dom.as_slice()[i] {
                continue;
            }
            let n = normals.as_slice()[i];
            let keep = if !n.iter().all(|v| v.is_finite()) {
                ex.non_finite += 1;
                false
            } else if relief_geom::norm3(n) < MIN_NORMAL_LENGTH {
                ex.zero += 1;
                false
            } else {
                let facing = relief_geom::dot3(
                    relief_geom::normalize3(n),
                    projection.toward_camera(col as f64, row as f64),
                );
                match params.min_facing_cos {
                    Some(m) if facing < m => {
                        ex.grazing += 1;
                        false
                    }
                    _ => {
                        if facing <= 0.05 {
                            grazing_kept += 1;
                        }
                        true
                    }
                }
            };
            dom.as_mut_slice()[i] = keep;
        }
    }
    if dom.count() == 0 {
        return Err(BiniError::NoValidNormals {
            non_finite: ex.non_finite,
            zero: ex.zero,
            grazing: ex.grazing,
        });
    }
    // Drop pixels without any 4-neighbour in the domain.
    let snapshot = dom.clone();
    for row in 0..h {
        for col in 0..w {
            if !snapshot.at(col, row) {
                continue;
            }
            let has = (col > 0 && snapshot.at(col - 1, row))
                || (col + 1 < w && snapshot.at(col + 1, row))
                || (row > 0 && snapshot.at(col, row - 1))
                || (row + 1 < h && snapshot.at(col, row + 1));
            if !has {
                dom.set(col, row, false);
                ex.isolated += 1;
            }
        }
    }
    if dom.count() == 0 {
        return Err(BiniError::OnlyIsolatedPixels(ex.isolated));
    }
    Ok((dom, ex, grazing_kept))
}
