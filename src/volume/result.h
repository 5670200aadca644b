// Moved to base/result.h; this forwarding include goes once every caller includes that.
#pragma once
#include "base/result.h"
