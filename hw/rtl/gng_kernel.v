// GNG kernel: node memory in LANES banks, a fused sweep (apply pending moves, kills, the previous
// winner's error, decay; nearest-two search and arg-max error), node write/read, clear.
// Node n lives in bank n % LANES, row n / LANES. Cycle counts are in docs/accelerator.md.
`timescale 1ns / 1ps
`include "gng_spec.vh"

module gng_kernel #(
    parameter LANES = 16,           // distance lanes (banks): a power of two, 1..64
    parameter N_MAX = `GNG_N_MAX    // node slots: a power of two, LANES..2**MARK_ENTRY_BITS
) (
    input  wire                          clk,
    input  wire                          rst,
    input  wire                          start,
    input  wire [31:0]                   cmd,
    /* verilator lint_off UNUSEDSIGNAL */
    input  wire [31:0]                   arg0,   // only the fields of the spec are used
    input  wire [31:0]                   arg1,
    input  wire [31:0]                   arg2,
    /* verilator lint_on UNUSEDSIGNAL */
    input  wire [31:0]                   arg3,
    input  wire [`GNG_N_ACTIVE_BITS-1:0] n_active,
    input  wire [`GNG_RATE_BITS-1:0]     rate_win,
    input  wire [`GNG_RATE_BITS-1:0]     rate_neigh,
    input  wire [`GNG_RATE_BITS-1:0]     decay,
    input  wire [`GNG_DIST2_BITS-1:0]    min_dist2,
    input  wire                          mark_push,
    input  wire                          mark_kill,
    input  wire [31:0]                   mark_word,
    output wire                          busy,
    output reg                           done,
    output wire [4:0]                    list_count,
    output reg  [31:0]                   cycles,
    output reg  [31:0]                   res_win,
    output reg  [31:0]                   res_max,
    output reg  [`GNG_ERR_BITS-1:0]      res_maxerr,
    output reg  [`GNG_DSUM_BITS-1:0]     dsum,
    output reg  [`GNG_COORD_BITS-1:0]    res_x,
    output reg  [`GNG_COORD_BITS-1:0]    res_y,
    output reg  [`GNG_ERR_BITS-1:0]      res_err,
    output reg                           res_valid
);
    localparam CW = `GNG_COORD_BITS;
    localparam EW = `GNG_ERR_BITS;
    localparam RW = `GNG_RATE_BITS;
    localparam DW = `GNG_DIST2_BITS;
    localparam SW = `GNG_SQRT_BITS;
    localparam FRAC = `GNG_COORD_FRAC_BITS;
    localparam RFRAC = `GNG_RATE_FRAC_BITS;
    localparam IW = $clog2(N_MAX);
    localparam ROWS = N_MAX / LANES;
    localparam ROWW = (ROWS > 1) ? $clog2(ROWS) : 1;
    localparam CNTW = $clog2(ROWS + 1);
    localparam LB = $clog2(LANES);
    localparam KN = 1 + DW + IW;      // nearest key {invalid, dist2, index}
    localparam KM = 1 + EW + IW;      // arg-max key {valid, error, ~index}
    localparam LM = `GNG_LIST_MAX;
    localparam MEB = `GNG_MARK_ENTRY_BITS;
    localparam [CW-1:0] COORD_ZERO = 0;

    // parameter checks at elaboration (an unknown module names the broken rule in the error)
    generate
        if (LANES < 1 || LANES > 64 || (LANES & (LANES - 1)) != 0) begin : g_bad_lanes
            GNG_LANES_must_be_a_power_of_two_in_1_to_64 bad_parameter();
        end
        if (N_MAX < LANES || N_MAX > (1 << MEB) || (N_MAX & (N_MAX - 1)) != 0) begin : g_bad_n_max
            GNG_N_MAX_must_be_a_power_of_two_from_LANES_to_2_pow_MARK_ENTRY_BITS bad_parameter();
        end
    endgenerate

    localparam S_IDLE = 4'd0, S_SWEEP = 4'd1, S_DRAIN = 4'd2, S_SQRT = 4'd3, S_WADD = 4'd4,
               S_NODE1 = 4'd5, S_NODE2 = 4'd6, S_CLEAR = 4'd7, S_DONE = 4'd8;

    // ---------------------------------------------------------------- control state
    reg [3:0]     state;
    /* verilator lint_off UNUSEDSIGNAL */
    reg [31:0]    cmd_r;          // spare command bits are ignored
    /* verilator lint_on UNUSEDSIGNAL */
    reg [CNTW-1:0] rd_row;
    reg [CNTW-1:0] last_row;
    reg [1:0]     drain;
    reg           s1_valid, s2_valid, s3_valid;
    reg [ROWW-1:0] s1_row, s2_row;
    reg [`GNG_SAMPLE_BITS-1:0] prev_x, prev_y;
    reg           win_pend;
    reg [IW-1:0]  win_idx;
    reg [SW-1:0]  root_r;
    reg [KN-1:0]  run1, run2;
    reg [KM-1:0]  run_max;
    reg [MEB-1:0] list_idx [0:LM-1];
    reg           list_k [0:LM-1];
    reg [4:0]     list_len;

    wire [2:0]  op = cmd_r[`GNG_CMD_OP_LSB +: `GNG_CMD_OP_BITS];
    wire        f_decay = cmd_r[`GNG_CMD_DECAY_BIT];
    wire        f_search = cmd_r[`GNG_CMD_SEARCH_BIT];
    wire [`GNG_SAMPLE_BITS-1:0] smp_x = cmd_r[`GNG_CMD_X_LSB +: `GNG_SAMPLE_BITS];
    wire [`GNG_SAMPLE_BITS-1:0] smp_y = cmd_r[`GNG_CMD_Y_LSB +: `GNG_SAMPLE_BITS];
    // one node's slot: the argument of WRITE/READ, or the winner while its error is updated
    wire          win_phase = (state == S_SQRT) || (state == S_WADD);
    wire [IW-1:0] node_sel = win_phase ? run1[IW-1:0] : arg0[IW-1:0];
    wire [ROWW-1:0] node_row;
    wire [LB > 0 ? LB-1 : 0:0] node_lane;
    generate
        if (LANES > 1) begin : g_split
            assign node_lane = node_sel[LB-1:0];
            if (ROWS > 1) begin : g_rows
                assign node_row = node_sel[IW-1:LB];
            end else begin : g_one_row
                assign node_row = 1'b0;
            end
        end else begin : g_single
            assign node_lane = 1'b0;
            assign node_row = node_sel;
        end
    endgenerate

    // rows a sweep covers: ceil(clamp(n_active, 1, N_MAX) / LANES)
    localparam NAW = `GNG_N_ACTIVE_BITS + 1;  // one bit more than N_ACTIVE, for the round-up sum
    localparam [NAW-1:0] ONE = 1;
    wire [NAW-1:0] n_clamped = (n_active == 0) ? ONE :
                               ({1'b0, n_active} > N_MAX[NAW-1:0]) ? N_MAX[NAW-1:0] : {1'b0, n_active};
    /* verilator lint_off UNUSEDSIGNAL */
    wire [NAW-1:0] rows_needed = (n_clamped + LANES[NAW-1:0] - ONE) >> LB;

    /* verilator lint_on UNUSEDSIGNAL */

    assign busy = (state != S_IDLE);
    assign list_count = list_len;

    // ---------------------------------------------------------------- per-lane datapath
    wire [LANES*KN-1:0] keys_near;
    wire [LANES*KM-1:0] keys_max;
    wire            rd_en = (state == S_SWEEP) || (state == S_NODE1) || (state == S_SQRT);
    wire [ROWW-1:0] rd_addr = (state == S_SWEEP) ? rd_row[ROWW-1:0] : node_row;
    wire [ROWW-1:0] wr_addr = (state == S_CLEAR) ? rd_row[ROWW-1:0] :
                              node_path ? node_row : s1_row;
    wire [LANES*CW-1:0] q_x_all, q_y_all;
    wire [LANES*EW-1:0] q_e_all;
    wire [LANES-1:0]    q_v_all;
    // the node write path (WRITE, and the winner's error += sqrt), shared by all lanes
    wire          node_path = (state == S_NODE1) || (state == S_WADD);
    wire          node_we = (state == S_NODE1 && op == `GNG_OP_WRITE) || (state == S_WADD && !skip);
    wire [CW-1:0] sel_x = q_x_all[node_lane*CW +: CW];
    wire [CW-1:0] sel_y = q_y_all[node_lane*CW +: CW];
    wire [EW-1:0] sel_e = q_e_all[node_lane*EW +: EW];
    wire [EW:0]   e_sum = {1'b0, sel_e} + {{(EW+1-SW){1'b0}}, root_r};
    wire [CW-1:0] nw_x = (state == S_WADD) ? sel_x : arg1[CW-1:0];
    wire [CW-1:0] nw_y = (state == S_WADD) ? sel_y : arg2[CW-1:0];
    wire [EW-1:0] nw_e = (state == S_WADD) ? (e_sum[EW] ? {EW{1'b1}} : e_sum[EW-1:0]) : arg3[EW-1:0];
    wire          nw_v = (state == S_WADD) ? 1'b1 : arg0[`GNG_ARG0_VALID_BIT];
    // marks: the row part of each entry is compared once for all lanes
    wire [LM-1:0] row_hit;
    genvar r;
    generate
        for (r = 0; r < LM; r = r + 1) begin : mark_row
            assign row_hit[r] = (r < list_len) &&
                                (list_idx[r][MEB-1:LB] == {{(MEB-LB-ROWW){1'b0}}, s1_row});
        end
    endgenerate

    genvar g;
    generate
        for (g = 0; g < LANES; g = g + 1) begin : lane
            // {error, y, x} is 72 bits: one 512x72 block RAM per lane; the valid bits in LUT RAM
            (* ram_style = "block" *) reg [EW+2*CW-1:0] mem_d [0:ROWS-1];
            reg          mem_v [0:ROWS-1];
            reg [EW+2*CW-1:0] q_d;
            reg          q_v;
            wire [CW-1:0] q_x = q_d[CW-1:0];
            wire [CW-1:0] q_y = q_d[2*CW-1:CW];
            wire [EW-1:0] q_e = q_d[EW+2*CW-1:2*CW];
            reg [CW-1:0] s2_x, s2_y;
            reg [EW-1:0] s2_e;
            reg          s2_v;
            reg [KN-1:0] k_near;
            reg [KM-1:0] k_max;

            localparam [31:0] G32 = g;
            /* verilator lint_off UNUSEDSIGNAL */
            wire [31:0] node1_w = ({{(32-ROWW){1'b0}}, s1_row} << LB) | G32;
            wire [31:0] node2_w = ({{(32-ROWW){1'b0}}, s2_row} << LB) | G32;
            /* verilator lint_on UNUSEDSIGNAL */
            wire [IW-1:0] node1 = node1_w[IW-1:0];
            wire [IW-1:0] node2 = node2_w[IW-1:0];

            // stage 1: pending operations on the row just read (row match shared by all lanes)
            reg is_n, is_k;
            integer k;
            always @* begin
                is_n = 1'b0;
                is_k = 1'b0;
                for (k = 0; k < LM; k = k + 1) begin
                    if (row_hit[k] && (LANES == 1 || list_idx[k][LB > 0 ? LB-1 : 0:0] == G32[LB > 0 ? LB-1 : 0:0])) begin
                        if (list_k[k]) is_k = 1'b1;
                        else is_n = 1'b1;
                    end
                end
            end
            wire is_w = win_pend && (node1 == win_idx);
            wire moving = is_w || is_n;
            wire [RW-1:0] rate = is_w ? rate_win : rate_neigh;
            wire signed [CW:0] dx1 = $signed({1'b0, prev_x, {FRAC{1'b0}}}) - $signed({1'b0, q_x});
            wire signed [CW:0] dy1 = $signed({1'b0, prev_y, {FRAC{1'b0}}}) - $signed({1'b0, q_y});
            wire signed [CW+RW+1:0] px = dx1 * $signed({1'b0, rate}) + (1 <<< (RFRAC - 1));
            wire signed [CW+RW+1:0] py = dy1 * $signed({1'b0, rate}) + (1 <<< (RFRAC - 1));
            /* verilator lint_off UNUSEDSIGNAL */
            wire signed [CW+RW+1:0] sx = px >>> RFRAC;
            wire signed [CW+RW+1:0] sy = py >>> RFRAC;
            /* verilator lint_on UNUSEDSIGNAL */
            wire [CW-1:0] x1 = moving ? q_x + sx[CW-1:0] : q_x;
            wire [CW-1:0] y1 = moving ? q_y + sy[CW-1:0] : q_y;
            wire [EW-1:0] e1 = q_e;
            /* verilator lint_off UNUSEDSIGNAL */
            wire [EW+RW-1:0] e_prod = e1 * decay;
            /* verilator lint_on UNUSEDSIGNAL */
            wire [EW-1:0] e2 = is_k ? {EW{1'b0}} : (f_decay ? e_prod[RFRAC +: EW] : e1);
            wire          v1 = q_v && !is_k;

            wire          we = (state == S_CLEAR) ||
                               (node_we && node_lane == g) ||
                               (s1_valid && state != S_CLEAR && !node_path);
            wire [CW-1:0] wx = (state == S_CLEAR) ? COORD_ZERO : node_path ? nw_x : x1;
            wire [CW-1:0] wy = (state == S_CLEAR) ? COORD_ZERO : node_path ? nw_y : y1;
            wire [EW-1:0] wdat_e = (state == S_CLEAR) ? {EW{1'b0}} : node_path ? nw_e : e2;
            wire          wv = (state == S_CLEAR) ? 1'b0 : node_path ? nw_v : v1;

            always @(posedge clk) begin
                if (we) begin
                    mem_d[wr_addr] <= {wdat_e, wy, wx};
                    mem_v[wr_addr] <= wv;
                end
                if (rd_en) begin
                    q_d <= mem_d[rd_addr];
                    q_v <= mem_v[rd_addr];
                end
            end

            // stage 2: squared distance to the new sample; stage-3 keys
            wire signed [CW:0] dx2 = $signed({1'b0, smp_x, {FRAC{1'b0}}}) - $signed({1'b0, s2_x});
            wire signed [CW:0] dy2 = $signed({1'b0, smp_y, {FRAC{1'b0}}}) - $signed({1'b0, s2_y});
            /* verilator lint_off UNUSEDSIGNAL */
            wire signed [2*CW+1:0] sq_x = dx2 * dx2;
            wire signed [2*CW+1:0] sq_y = dy2 * dy2;
            /* verilator lint_on UNUSEDSIGNAL */
            wire [DW-1:0]   d2 = sq_x[DW-1:0] + sq_y[DW-1:0];

            always @(posedge clk) begin
                if (s1_valid) begin
                    s2_x <= x1;
                    s2_y <= y1;
                    s2_e <= e2;
                    s2_v <= v1;
                end
                if (s2_valid) begin
                    k_near <= {~s2_v, d2, node2};
                    k_max <= {s2_v, s2_e, ~node2};
                end
            end

            assign keys_near[g*KN +: KN] = k_near;
            assign keys_max[g*KM +: KM] = k_max;
            assign q_x_all[g*CW +: CW] = q_x;
            assign q_y_all[g*CW +: CW] = q_y;
            assign q_e_all[g*EW +: EW] = q_e;
            assign q_v_all[g] = q_v;
        end
    endgenerate

    // ---------------------------------------------------------------- stage 3: lane reduction
    // A heap-ordered tree: a left subtree always holds lower node indices than its right sibling, and
    // earlier rows lower ones than the current row, so comparing {invalid, dist2} (or {valid, error})
    // with ties going left gives the lowest index among equals without comparing indices.
    // (one behavioural block rather than a net per tree node: Icarus simulates it several times faster)
    reg [KN-1:0] t1 [0:2*LANES-2];
    reg [KN-1:0] t2 [0:2*LANES-2];
    reg [KM-1:0] tm [0:2*LANES-2];
    integer h;
    always @* begin
        for (h = 0; h < LANES; h = h + 1) begin
            t1[LANES-1+h] = keys_near[h*KN +: KN];
            t2[LANES-1+h] = {KN{1'b1}};
            tm[LANES-1+h] = keys_max[h*KM +: KM];
        end
        for (h = LANES - 2; h >= 0; h = h - 1) begin
            if (t1[2*h+1][KN-1:IW] <= t1[2*h+2][KN-1:IW]) begin
                t1[h] = t1[2*h+1];
                t2[h] = (t2[2*h+1][KN-1:IW] <= t1[2*h+2][KN-1:IW]) ? t2[2*h+1] : t1[2*h+2];
            end else begin
                t1[h] = t1[2*h+2];
                t2[h] = (t1[2*h+1][KN-1:IW] <= t2[2*h+2][KN-1:IW]) ? t1[2*h+1] : t2[2*h+2];
            end
            tm[h] = (tm[2*h+1][KM-1:IW] >= tm[2*h+2][KM-1:IW]) ? tm[2*h+1] : tm[2*h+2];
        end
    end
    wire [KN-1:0] row1 = t1[0];
    wire [KN-1:0] row2 = t2[0];
    wire [KM-1:0] row_max = tm[0];
    wire          run_left = run1[KN-1:IW] <= row1[KN-1:IW];
    wire [KN-1:0] m1 = run_left ? run1 : row1;
    wire [KN-1:0] m2 = run_left ? ((run2[KN-1:IW] <= row1[KN-1:IW]) ? run2 : row1)
                                : ((run1[KN-1:IW] <= row2[KN-1:IW]) ? run1 : row2);

    // ---------------------------------------------------------------- square root of the winner
    wire [DW-1:0] win_d2 = run1[IW +: DW];
    wire          found2 = !run2[KN-1];
    wire          skip = (win_d2 < min_dist2);
    wire          finish = (state == S_DRAIN) && (drain == 2'd0);
    wire          sqrt_start = finish && f_search && found2;
    wire          sqrt_done;
    wire [SW-1:0] sqrt_root;
    gng_isqrt #(.IN_BITS(DW), .PER_CYCLE(`GNG_SQRT_BITS_PER_CYCLE)) u_sqrt (
        .clk(clk), .rst(rst), .start(sqrt_start), .value(win_d2),
        .done(sqrt_done), .root(sqrt_root)
    );

    // ---------------------------------------------------------------- sequencing
    integer p;
    wire [4:0] mark_count = {3'b000, mark_word[`GNG_MARK_COUNT_LSB +: 2]};
    always @(posedge clk) begin
        done <= 1'b0;
        if (rst) begin
            state <= S_IDLE;
            cmd_r <= 32'd0;
            rd_row <= 0;
            last_row <= 0;
            drain <= 2'd0;
            s1_valid <= 1'b0;
            s2_valid <= 1'b0;
            s3_valid <= 1'b0;
            s1_row <= 0;
            s2_row <= 0;
            prev_x <= 0;
            prev_y <= 0;
            win_pend <= 1'b0;
            win_idx <= 0;
            root_r <= 0;
            run1 <= {KN{1'b1}};
            run2 <= {KN{1'b1}};
            run_max <= {KM{1'b0}};
            list_len <= 5'd0;
            cycles <= 32'd0;
            res_win <= 32'd0;
            res_max <= 32'd0;
            res_maxerr <= 0;
            dsum <= 0;
            res_x <= 0;
            res_y <= 0;
            res_err <= 0;
            res_valid <= 1'b0;
        end else begin
            if (busy) cycles <= cycles + 32'd1;
            s1_valid <= (state == S_SWEEP);
            s1_row <= rd_row[ROWW-1:0];
            s2_valid <= s1_valid;
            s2_row <= s1_row;
            s3_valid <= s2_valid;
            if (s3_valid) begin
                run1 <= m1;
                run2 <= m2;
                if (row_max[KM-1:IW] > run_max[KM-1:IW]) run_max <= row_max;
            end
            if (mark_push && state == S_IDLE) begin
                /* verilator lint_off WIDTHEXPAND */
                for (p = 0; p < `GNG_MARKS_PER_WORD; p = p + 1) begin
                    if (p < mark_count && list_len + p < LM) begin
                        list_idx[list_len + p] <= mark_word[p*MEB +: MEB];
                        list_k[list_len + p] <= mark_kill;
                    end
                end
                /* verilator lint_on WIDTHEXPAND */
                list_len <= (list_len + mark_count > LM) ? LM[4:0] : list_len + mark_count;
            end
            case (state)
                S_IDLE: if (start) begin
                    cmd_r <= cmd;
                    cycles <= 32'd1;
                    rd_row <= 0;
                    last_row <= rows_needed[CNTW-1:0] - 1'b1;
                    run1 <= {KN{1'b1}};
                    run2 <= {KN{1'b1}};
                    run_max <= {KM{1'b0}};
                    case (cmd[`GNG_CMD_OP_LSB +: `GNG_CMD_OP_BITS])
                        `GNG_OP_SWEEP: state <= S_SWEEP;
                        `GNG_OP_WRITE, `GNG_OP_READ: state <= S_NODE1;
                        `GNG_OP_CLEAR: state <= S_CLEAR;
                        default: state <= S_DONE;
                    endcase
                end
                S_SWEEP: begin
                    rd_row <= rd_row + 1'b1;
                    if (rd_row == last_row) begin
                        state <= S_DRAIN;
                        drain <= `GNG_SWEEP_PIPE;
                    end
                end
                S_DRAIN: begin
                    if (drain != 2'd0) begin
                        drain <= drain - 2'd1;
                    end else begin
                        res_max <= run_max[KM-1] ? {1'b1, {(31-IW){1'b0}}, ~run_max[IW-1:0]} : 32'd0;
                        res_maxerr <= run_max[KM-1] ? run_max[IW +: EW] : {EW{1'b0}};
                        list_len <= 5'd0;
                        win_pend <= 1'b0;
                        if (f_search) begin
                            res_win <= found2 ? {1'b1, {(`GNG_INDEX_BITS-IW){1'b0}}, run2[IW-1:0],
                                                 skip, {(`GNG_INDEX_BITS-IW){1'b0}}, run1[IW-1:0]} : 32'd0;
                        end
                        state <= sqrt_start ? S_SQRT : S_DONE;
                    end
                end
                S_SQRT: if (sqrt_done) begin
                    dsum <= dsum + {{(`GNG_DSUM_BITS-SW){1'b0}}, sqrt_root};
                    root_r <= sqrt_root;
                    if (!skip) begin
                        win_pend <= 1'b1;
                        win_idx <= run1[IW-1:0];
                        prev_x <= smp_x;
                        prev_y <= smp_y;
                    end
                    state <= S_WADD;
                end
                S_WADD: state <= S_DONE;  // the winner's error += sqrt is written in this cycle
                S_NODE1: state <= S_NODE2;
                S_NODE2: begin
                    if (op == `GNG_OP_READ) begin
                        res_x <= q_x_all[node_lane*CW +: CW];
                        res_y <= q_y_all[node_lane*CW +: CW];
                        res_err <= q_e_all[node_lane*EW +: EW];
                        res_valid <= q_v_all[node_lane];
                    end
                    state <= S_DONE;
                end
                S_CLEAR: begin
                    rd_row <= rd_row + 1'b1;
                    if (rd_row == ROWS[CNTW-1:0] - 1'b1) state <= S_DONE;
                    list_len <= 5'd0;
                    win_pend <= 1'b0;
                    dsum <= 0;
                    prev_x <= 0;
                    prev_y <= 0;
                end
                default: begin  // S_DONE
                    done <= 1'b1;
                    state <= S_IDLE;
                end
            endcase
        end
    end
endmodule
