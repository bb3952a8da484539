// The streaming update engine (gng_update) as a peripheral: its AXI4-Stream ports, irq, and an AXI4-Lite
// register file for the ARM (hw/gng_spec.toml, UPD_REG_*): CTRL (clear, irq acknowledge and enable,
// status), MAX_AGE, CYCLES, INFO. The ARM writes MAX_AGE and CTRL once per epoch and nothing per pair.
// The AXI4-Lite side is gng_axil_regs: AW and W accepted independently, each held until the other has
// arrived and the B channel is free, so either may lead and BREADY low never loses a write.
// A clear written while the engine is busy waits until it is idle (the input stream stalls meanwhile).
`timescale 1ns / 1ps
`default_nettype none
`include "gng_spec.vh"

module gng_update_axil #(
    parameter N_MAX = `GNG_N_MAX,   // nodes: a power of two, 4..2**MARK_ENTRY_BITS (checked in gng_update)
    parameter DEG = `GNG_DEG_MAX    // adjacency entries per row: 2..16 (checked in gng_update)
) (
    input  wire        clk,
    input  wire        rst,
    input  wire [7:0]  s_axil_awaddr,
    input  wire        s_axil_awvalid,
    output wire        s_axil_awready,
    input  wire [31:0] s_axil_wdata,
    input  wire [3:0]  s_axil_wstrb,     // registers are written whole
    input  wire        s_axil_wvalid,
    output wire        s_axil_wready,
    output wire [1:0]  s_axil_bresp,
    output wire        s_axil_bvalid,
    input  wire        s_axil_bready,
    input  wire [7:0]  s_axil_araddr,
    input  wire        s_axil_arvalid,
    output wire        s_axil_arready,
    output wire [31:0] s_axil_rdata,
    output wire [1:0]  s_axil_rresp,
    output wire        s_axil_rvalid,
    input  wire        s_axil_rready,
    input  wire [31:0] s_axis_tdata,
    input  wire        s_axis_tvalid,
    input  wire        s_axis_tlast,
    output wire        s_axis_tready,
    output wire [31:0] m_axis_tdata,
    output wire        m_axis_tvalid,
    output wire        m_axis_tlast,
    input  wire        m_axis_tready,
    output wire        irq
);
    localparam AW = `GNG_AGE_BITS;

    reg [AW-1:0] max_age;
    reg          clear_req, irq_ack, irq_en;
    wire         busy, pending;
    wire [31:0]  cycles;

    gng_update #(.N_MAX(N_MAX), .DEG(DEG)) u_upd (
        .clk(clk), .rst(rst), .max_age(max_age), .clear(clear_req), .irq_ack(irq_ack),
        .busy(busy), .irq(pending), .cycles(cycles),
        .s_axis_tdata(s_axis_tdata), .s_axis_tvalid(s_axis_tvalid), .s_axis_tlast(s_axis_tlast),
        .s_axis_tready(s_axis_tready),
        .m_axis_tdata(m_axis_tdata), .m_axis_tvalid(m_axis_tvalid), .m_axis_tlast(m_axis_tlast),
        .m_axis_tready(m_axis_tready));

    assign irq = pending && irq_en;

    wire        wr_fire;
    wire [7:0]  waddr, raddr;
    /* verilator lint_off UNUSEDSIGNAL */  // the registers are narrower than a word; reads have no side effect
    wire [31:0] wdata;
    wire        rd_fire;
    /* verilator lint_on UNUSEDSIGNAL */
    reg  [31:0] rmux;
    gng_axil_regs #(.ADDR_BITS(8)) u_regs (
        .clk(clk), .rst(rst),
        .s_axil_awaddr(s_axil_awaddr), .s_axil_awvalid(s_axil_awvalid), .s_axil_awready(s_axil_awready),
        .s_axil_wdata(s_axil_wdata), .s_axil_wstrb(s_axil_wstrb), .s_axil_wvalid(s_axil_wvalid),
        .s_axil_wready(s_axil_wready), .s_axil_bresp(s_axil_bresp), .s_axil_bvalid(s_axil_bvalid),
        .s_axil_bready(s_axil_bready), .s_axil_araddr(s_axil_araddr), .s_axil_arvalid(s_axil_arvalid),
        .s_axil_arready(s_axil_arready), .s_axil_rdata(s_axil_rdata), .s_axil_rresp(s_axil_rresp),
        .s_axil_rvalid(s_axil_rvalid), .s_axil_rready(s_axil_rready),
        .wr_en(wr_fire), .wr_addr(waddr), .wr_data(wdata), .rd_en(rd_fire), .rd_addr(raddr), .rd_data(rmux));

    always @(posedge clk) begin
        if (rst) begin
            max_age <= {AW{1'b0}};
            clear_req <= 1'b0;
            irq_ack <= 1'b0;
            irq_en <= 1'b0;
        end else begin
            irq_ack <= 1'b0;
            if (clear_req && !busy) clear_req <= 1'b0;  // the engine takes it in this cycle
            if (wr_fire) begin
                case (waddr)
                    `GNG_UPD_REG_CTRL: begin
                        if (wdata[`GNG_UPD_CTRL_CLEAR_BIT]) clear_req <= 1'b1;
                        irq_ack <= wdata[`GNG_UPD_CTRL_IRQ_BIT];
                        irq_en <= wdata[`GNG_UPD_CTRL_IRQ_EN_BIT];
                    end
                    `GNG_UPD_REG_MAX_AGE: max_age <= wdata[AW-1:0];
                    default: ;
                endcase
            end
        end
    end

    always @* begin
        case (raddr)
            `GNG_UPD_REG_CTRL: rmux = ({31'd0, pending} << `GNG_UPD_CTRL_IRQ_BIT)
                                    | ({31'd0, busy || clear_req} << `GNG_UPD_CTRL_BUSY_BIT)
                                    | ({31'd0, irq_en} << `GNG_UPD_CTRL_IRQ_EN_BIT);
            `GNG_UPD_REG_MAX_AGE: rmux = {{(32 - AW){1'b0}}, max_age};
            `GNG_UPD_REG_CYCLES: rmux = cycles;
            `GNG_UPD_REG_INFO: rmux = (N_MAX << `GNG_INFO_NMAX_LSB) | DEG;
            default: rmux = 32'd0;
        endcase
    end
endmodule
