"""The one exception type for problems a user can fix.

    GaitlabError            bad input or an impossible request, with a message written for the user
                            (what is wrong and what to do). The CLI prints it as
                            `gaitlab: error: <message>`; the API answers with problem JSON.

Everything else that escapes is a bug: the CLI and the service log it as such.
"""


class GaitlabError(Exception):
    """A problem the user can fix; `str(error)` is the one-line message shown to them."""
