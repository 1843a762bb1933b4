//! Ensembles over simulated-set draws: one member per draw (the manifests of one simulated training set), the
//! answer the members' mean probability.
//!
//! Why: a model trained on simulated faults depends on which simulated set it saw far more than on the search's
//! seed (`docs/results.md`, "Ensembles over simulated-set draws"); averaging members trained on independent draws
//! averages that luck out.
//!
//! How: every member is trained as [`train_from_manifests`] trains one model, its own search over its own draw, at
//! the first member's sample rate. Reusing the first member's parameters for the others (one search, then a fit
//! per draw) was measured and scored lower: the first draw's parameters carry its luck to every member
//! (`docs/results.md`). Each member's parameters and leave-one-group-out scores go into the model's metadata
//! (`ensemble.members`); the metadata's `training`, `cross_validation` and the search history are the first
//! member's.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use crate::model_file::{MemberSummary, MAX_MEMBERS};
use crate::training::run::{train_from_manifests, RunError, TrainValidOptions, TrainedModel};

/// Train one member per draw (`draws[i]` = the manifests of draw `i`) and gather them into one model.
/// `progress(calls done, calls total)` counts every member's search calls, member after member; `cancel` is
/// honoured as [`train_from_manifests`] honours it.
pub fn train_ensemble(
    draws: &[Vec<PathBuf>],
    opts: &TrainValidOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
    cancel: &AtomicBool,
) -> Result<TrainedModel, RunError> {
    let (first, rest) = draws.split_first().ok_or(RunError::NoDraws)?;
    if draws.len() > MAX_MEMBERS {
        return Err(RunError::TooManyDraws { draws: draws.len(), max: MAX_MEMBERS });
    }
    let calls = opts.calls();
    let total = calls * draws.len();
    let mut model = train_from_manifests(first, opts, &|done, _| progress(done, total), cancel)?;
    let mut members = vec![summary_of(&model)];
    let later = opts.with_default_target_rate(model.metadata.training.sample_rate_hz_range.low());
    for (i, draw) in rest.iter().enumerate() {
        let member = i + 2;
        let offset = calls * (i + 1);
        let trained = train_from_manifests(draw, &later, &|done, _| progress(offset + done, total), cancel)?;
        let (found, expected) = (&trained.metadata.bearing, &model.metadata.bearing);
        if found != expected {
            let (found, expected) = (Box::new(*found), Box::new(*expected));
            return Err(RunError::MemberBearing { member, found, expected });
        }
        if trained.pipeline.classes() != model.pipeline.classes() {
            let (found, expected) = (trained.pipeline.classes().to_vec(), model.pipeline.classes().to_vec());
            return Err(RunError::MemberClasses { member, found, expected });
        }
        members.push(summary_of(&trained));
        model.other_members.push(trained.pipeline);
    }
    if !rest.is_empty() {
        model.metadata = model.metadata.with_ensemble(members);
    }
    Ok(model)
}

/// What the model file records of one member.
fn summary_of(model: &TrainedModel) -> MemberSummary {
    MemberSummary {
        manifest_hash: model.metadata.training.manifest_hash.clone(),
        windows_per_label: model.metadata.training.windows_per_label.clone(),
        encoder: model.metadata.encoder,
        svm: model.metadata.svm,
        cross_validation: model.metadata.cross_validation.clone(),
    }
}
