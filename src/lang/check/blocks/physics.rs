//! `physics { viscosity laminar [tensor]|artificial α  boundary noslip|dbc
//! sound auto|<speed>  diffusion off|δ  shifting on|off  pressure
//! plain|corrected  continuity plain|corrected }`, every item optional.

use super::ItemsSeen;
use crate::case::{
    ContinuityForm, Physics, PressureGradient, SoundSpeed, ViscosityModel, WallModel,
};
use crate::lang::check::vocab::{self, PHYSICS};
use crate::lang::check::Checker;
use crate::lang::syntax::{self, Rule};
use crate::lang::units::Dimension;
use pest::iterators::Pair;

/// The physics of a case that says nothing of it.
fn default_physics() -> Physics {
    Physics {
        viscosity: ViscosityModel::Laminar,
        wall: WallModel::NoSlip,
        sound: SoundSpeed::Auto,
        diffusion: None,
        shifting: None,
        pressure: PressureGradient::Plain,
        continuity: ContinuityForm::Plain,
    }
}

impl Checker {
    pub(in crate::lang::check) fn physics(
        &mut self,
        block: Option<Pair<'_, Rule>>,
    ) -> Option<Physics> {
        let Some(block) = block else {
            return Some(default_physics());
        };
        let mut seen = ItemsSeen::default();
        let mut physics = default_physics();
        let mut bad = false;
        for item in syntax::after_keyword(block) {
            let rule = item.as_rule();
            let key = match rule {
                Rule::viscosity_model => "viscosity",
                Rule::boundary_item => "boundary",
                Rule::sound_item => "sound",
                Rule::diffusion_item => "diffusion",
                Rule::shifting_item => "shifting",
                Rule::pressure_form => "pressure",
                Rule::continuity_form => "continuity",
                Rule::unknown_physics => {
                    self.unknown_keyword(item, &PHYSICS);
                    continue;
                }
                _ => continue,
            };
            if !seen.first(self, key, PHYSICS.label, syntax::keyword_span(&item)) {
                continue;
            }
            match rule {
                Rule::viscosity_model => {
                    // `laminar [tensor]`, or `artificial <alpha>`.
                    let tensor =
                        syntax::after_keyword(item.clone()).any(|n| n.as_rule() == Rule::k_tensor);
                    let alpha = syntax::after_keyword(item).find(|n| n.as_rule() == Rule::number);
                    physics.viscosity = match alpha {
                        Some(n) => {
                            match self.positive_number(&n, "the artificial viscosity α", false) {
                                Some(alpha) => ViscosityModel::Artificial { alpha },
                                None => {
                                    bad = true;
                                    continue;
                                }
                            }
                        }
                        None if tensor => ViscosityModel::LaminarTensor,
                        None => ViscosityModel::Laminar,
                    };
                }
                Rule::boundary_item => {
                    physics.wall =
                        vocab::word_value(vocab::WALL_MODELS, syntax::argument(item).as_str());
                }
                Rule::sound_item => {
                    let arg = syntax::argument(item);
                    if arg.as_rule() == Rule::k_auto {
                        physics.sound = SoundSpeed::Auto;
                    } else {
                        self.spans.sound = Some(syntax::span(&arg));
                        match self.positive(arg, Dimension::Velocity, "the sound speed") {
                            Some(c) => physics.sound = SoundSpeed::Fixed(c),
                            None => bad = true,
                        }
                    }
                }
                Rule::diffusion_item => {
                    let arg = syntax::argument(item);
                    if arg.as_rule() == Rule::k_off {
                        physics.diffusion = None;
                    } else {
                        match self.positive_number(&arg, "the diffusion coefficient δ", true) {
                            Some(d) => physics.diffusion = Some(d),
                            None => bad = true,
                        }
                    }
                }
                Rule::shifting_item => {
                    physics.shifting = Some(syntax::argument(item).as_rule() == Rule::k_on);
                }
                Rule::pressure_form => {
                    physics.pressure = if syntax::argument(item).as_rule() == Rule::k_corrected {
                        PressureGradient::Corrected
                    } else {
                        PressureGradient::Plain
                    };
                }
                Rule::continuity_form => {
                    physics.continuity = if syntax::argument(item).as_rule() == Rule::k_corrected {
                        ContinuityForm::Corrected
                    } else {
                        ContinuityForm::Plain
                    };
                }
                _ => {}
            }
        }
        (!bad).then_some(physics)
    }
}
