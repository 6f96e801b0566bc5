"""Settings: Hydra's Compose API over ``conf/``, checked, as a plain dict for the kernels."""

from sins_cli.config.compose import (ConfigError, Name, check_inputs, compose_config, conf_dir, config_hash,
                                     group_options, label, parse_override, settings_of)

__all__ = ["ConfigError", "Name", "check_inputs", "compose_config", "conf_dir", "config_hash", "group_options",
           "label", "parse_override", "settings_of"]
