//! What a checkpoint holds of EVA-Gen's learner, and its restoration.

use super::{EvaGen, Heard, Replayed};
use crate::checkpoint::{
    f32_bytes, f32s, load_module, load_optimizer, module_bytes, optimizer_bytes, pack, unpack,
};
use crate::eva::twin::UniformTwin;

impl EvaGen {
    /// The learner's state for a checkpoint: its random stream, denoiser and messenger with
    /// their optimizers, the EMA target encoder, the diffusion replay and the running moments
    /// of z and y.
    pub fn to_bytes(&self) -> Result<Vec<u8>, String> {
        let replay: Vec<Vec<u8>> = self
            .replay
            .iter()
            .map(|r| {
                let h = &r.heard;
                let fields = [&r.z, &h.obs, &h.mix, &h.noise, &h.fraction, &r.w].map(|v| f32_bytes(v));
                pack(&fields.each_ref().map(|f| &f[..]))
            })
            .collect();
        let sections = [
            serde_json::to_vec(&self.rng).map_err(|e| e.to_string())?,
            module_bytes(&self.denoiser)?,
            optimizer_bytes(&self.denoiser_optim)?,
            module_bytes(&self.vib)?,
            optimizer_bytes(&self.vib_optim)?,
            module_bytes(self.target.target())?,
            pack(&replay.iter().map(|r| &r[..]).collect::<Vec<_>>()),
            self.latents.to_bytes(),
            self.cib_targets.to_bytes(),
            self.twin.as_ref().map_or(Ok(Vec::new()), UniformTwin::to_bytes)?,
            self.acting.as_ref().map_or(Ok(Vec::new()), |e| module_bytes(e.target()))?,
        ];
        Ok(pack(&sections.each_ref().map(|s| &s[..])))
    }

    /// Restores the state of [`Self::to_bytes`] into a learner built from the same config.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), String> {
        let [
            rng,
            denoiser,
            denoiser_optim,
            vib,
            vib_optim,
            target,
            replay,
            latents,
            cib_targets,
            twin,
            acting,
        ] = unpack(bytes)?[..]
        else {
            return Err("expected 11 sections (a checkpoint of this build's EVA-Gen)".into());
        };
        if let Some(t) = &mut self.twin {
            t.restore(twin).map_err(|e| format!("uniform twin: {e}"))?;
        }
        self.latents.restore(latents).map_err(|e| format!("latent moments: {e}"))?;
        self.cib_targets.restore(cib_targets).map_err(|e| format!("CIB target moments: {e}"))?;
        self.rng = serde_json::from_slice(rng).map_err(|e| format!("random stream: {e}"))?;
        self.denoiser = load_module(&self.denoiser, denoiser, "denoiser")?;
        self.denoiser_optim = load_optimizer(&self.denoiser_optim, denoiser_optim, "denoiser optimizer")?;
        self.networks_changed();
        self.vib = load_module(&self.vib, vib, "messenger")?;
        self.vib_optim = load_optimizer(&self.vib_optim, vib_optim, "messenger optimizer")?;
        let target = load_module(self.target.target(), target, "target encoder")?;
        self.target.set_target(target);
        if let Some(ema) = &mut self.acting {
            let copy = load_module(ema.target(), acting, "acting denoiser")?;
            ema.set_target(copy);
        }
        let r = &self.record;
        let want = [
            r.z.len(),
            r.heard.obs.len(),
            r.heard.mix.len(),
            r.heard.noise.len(),
            r.sigma.len(),
            r.sigma.len(),
        ];
        self.replay.clear();
        for rollout in unpack(replay)? {
            let fields = unpack(rollout)?.into_iter().map(f32s).collect::<Result<Vec<_>, _>>()?;
            let lens: Vec<usize> = fields.iter().map(Vec::len).collect();
            if lens != want {
                return Err(format!("replay rollout of sizes {lens:?}, this config has {want:?}"));
            }
            let [z, obs, mix, noise, fraction, w] = <[Vec<f32>; 6]>::try_from(fields).expect("six fields");
            self.replay.push_back(Replayed { z, heard: Heard { obs, mix, noise, fraction }, w });
        }
        Ok(())
    }
}
