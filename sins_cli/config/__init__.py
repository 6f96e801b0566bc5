"""Settings: Hydra's Compose API over ``conf/``, checked against typed fields, as a plain dict for the kernels.

``schema.py`` holds every key's type, range and meaning; ``checks.py`` the checks;
``compose.py`` the composition; ``inputs.py`` the world and case files a config names.
"""

from sins_cli.config.checks import Name, check_name, parse_address
from sins_cli.config.compose import (check_inputs, compose_config, conf_dir, config_hash, group_options,
                                     parse_override, settings_of)
from sins_cli.config.errors import ConfigError, label

__all__ = ["ConfigError", "Name", "check_inputs", "check_name", "compose_config", "conf_dir", "config_hash",
           "group_options", "label", "parse_address", "parse_override", "settings_of"]
